//! Deforming OBJ meshes and textures load with the right keys and attributes.

use glam::{Vec2, Vec3};
use staa::scene::{load_scene, Albedo, TextureFilter};
use staa::Error;
use std::path::PathBuf;

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/deform").join(name)
}

fn close(a: Vec3, b: Vec3) -> bool {
    (a - b).abs().max_element() <= 1e-6
}

const POSE0: [[f32; 3]; 4] = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]];
const POSE1: [[f32; 3]; 4] = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.5]];
const POSE2: [[f32; 3]; 4] = [[1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [2.0, 1.0, 0.0], [1.0, 1.0, 0.5]];

#[test]
fn deforming_obj_keys() {
    let s = load_scene(&fixture("deform.toml"), &[]).unwrap();
    let m = &s.objects[0].mesh;
    assert_eq!(m.segments(), 4);
    assert_eq!(m.triangles(), vec![[0, 1, 2], [0, 2, 3]]);
    let offset = Vec3::new(0.0, 0.0, -3.0);
    let lerp = |a: [f32; 3], b: [f32; 3], u: f32| Vec3::from(a) + (Vec3::from(b) - Vec3::from(a)) * u;
    for v in 0..4 {
        // t = k/4 is scene time k/4: poses at 0, 0.5, 1, halfway between them at 0.25, 0.75.
        let want = [
            lerp(POSE0[v], POSE0[v], 0.0),
            lerp(POSE0[v], POSE1[v], 0.5),
            lerp(POSE1[v], POSE1[v], 0.0),
            lerp(POSE1[v], POSE2[v], 0.5),
            lerp(POSE2[v], POSE2[v], 0.0),
        ];
        for (k, w) in want.iter().enumerate() {
            assert!(close(m.keys()[k][v], *w + offset), "key {k} vertex {v}: {} vs {}", m.keys()[k][v], *w + offset);
        }
        // Rest pose = key 0's local positions; uvs from key 0.
        assert_eq!(m.rest()[v], Vec3::from(POSE0[v]));
    }
    assert_eq!(m.uvs().unwrap()[2], Vec2::new(1.0, 1.0));
    // Smooth normals per key, unit length; vertex 3's normal turns from +Z to (0, -1, 1)/√2.
    let n = m.normals().unwrap();
    assert_eq!(n.len(), 5);
    assert!(close(n[0][3], Vec3::Z));
    assert!(close(n[2][3], Vec3::new(0.0, -1.0, 1.0).normalize()));
    let mid = (Vec3::Z + Vec3::new(0.0, -1.0, 1.0)) / 2.0;
    assert!(close(n[1][3], mid.normalize()));
    assert!(n.iter().flatten().all(|v| (v.length() - 1.0).abs() < 1e-6));
}

#[test]
fn deformation_with_a_transform_and_shutter() {
    // Shutter from scene time 0.5 to 1: the poses 1 → 2, while the object moves up.
    let sets = [
        ("shutter.open", "0.5"),
        ("objects.0.motion_segments", "2"),
        ("objects.0.keys", "[{ time = 0.5, translate = [0, 0, -3] }, { time = 1.0, translate = [0, 2, -3] }]"),
    ];
    let sets: Vec<(String, String)> = sets.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
    let s = load_scene(&fixture("deform.toml"), &sets).unwrap();
    let m = &s.objects[0].mesh;
    assert_eq!(m.segments(), 2);
    for v in 0..4 {
        let p1 = Vec3::from(POSE1[v]);
        let p2 = Vec3::from(POSE2[v]);
        assert!(close(m.keys()[0][v], p1 + Vec3::new(0.0, 0.0, -3.0)));
        assert!(close(m.keys()[1][v], (p1 + p2) / 2.0 + Vec3::new(0.0, 1.0, -3.0)));
        assert!(close(m.keys()[2][v], p2 + Vec3::new(0.0, 2.0, -3.0)));
    }
}

fn write_png(path: &std::path::Path) {
    let f = std::fs::File::create(path).unwrap();
    let mut enc = png::Encoder::new(std::io::BufWriter::new(f), 2, 2);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut w = enc.write_header().unwrap();
    w.write_image_data(&[255, 255, 255, 0, 0, 0, 0, 0, 0, 255, 255, 255]).unwrap();
}

#[test]
fn textures_load_and_need_uvs() {
    let dir = tempfile::tempdir().unwrap();
    write_png(&dir.path().join("tex.png"));
    let scene = dir.path().join("s.toml");
    std::fs::write(
        &scene,
        "[materials.t]\nalbedo = { texture = \"tex.png\" }\n\
         [[objects]]\nshape = { quad = { size = [1, 1] } }\nmaterial = \"t\"\n\
         [[objects]]\nname = \"cube\"\nshape = { box = { min = [0, 0, 0], max = [1, 1, 1], face_uvs = true } }\nmaterial = \"t\"\n",
    )
    .unwrap();
    let s = load_scene(&scene, &[]).unwrap();
    match &s.objects[0].material.albedo {
        Albedo::Texture(t, filter) => {
            assert_eq!(*filter, TextureFilter::Bilinear, "bilinear is the default");
            assert_eq!((t.width, t.height), (2, 2));
            assert_eq!(t.texels[0], Vec3::ONE);
            assert_eq!(t.texels[1], Vec3::ZERO);
            assert_eq!(t.path, dir.path().join("tex.png"));
        }
        other => panic!("{other:?}"),
    }
    assert!(s.objects[1].mesh.uvs().is_some());
    // Without face uvs a box has no texture coordinates: an error at the object's material.
    let e = load_scene(&scene, &[("objects.1.shape.box.face_uvs".into(), "false".into())]).unwrap_err();
    match e {
        Error::Invalid { at: Some(at), message } => {
            assert_eq!(at.line, Some(9), "{message}");
            assert!(message.contains("cube") && message.contains("face_uvs"), "{message}");
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn texture_filter_setting() {
    let dir = tempfile::tempdir().unwrap();
    write_png(&dir.path().join("tex.png"));
    let scene = dir.path().join("s.toml");
    let text = |albedo: &str| {
        format!(
            "[materials.t]\nalbedo = {albedo}\n\
             [[objects]]\nshape = {{ quad = {{ size = [1, 1] }} }}\nmaterial = \"t\"\n"
        )
    };
    let filter_of = |albedo: &str| {
        std::fs::write(&scene, text(albedo)).unwrap();
        load_scene(&scene, &[]).map(|s| match &s.objects[0].material.albedo {
            Albedo::Texture(_, f) => *f,
            other => panic!("{other:?}"),
        })
    };
    assert_eq!(filter_of("{ texture = \"tex.png\", filter = \"nearest\" }").unwrap(), TextureFilter::Nearest);
    assert_eq!(filter_of("{ filter = \"nearest\", texture = \"tex.png\" }").unwrap(), TextureFilter::Nearest);
    assert_eq!(filter_of("{ texture = \"tex.png\", filter = \"bilinear\" }").unwrap(), TextureFilter::Bilinear);
    // `--set` reaches it.
    std::fs::write(&scene, text("{ texture = \"tex.png\" }")).unwrap();
    let s = load_scene(&scene, &[("materials.t.albedo.filter".into(), "\"nearest\"".into())]).unwrap();
    assert!(matches!(s.objects[0].material.albedo, Albedo::Texture(_, TextureFilter::Nearest)));
    // Bad values and misplaced filters are errors at the albedo's line (2).
    for (albedo, want) in [
        ("{ texture = \"tex.png\", filter = \"trilinear\" }", "unknown variant `trilinear`"),
        ("{ texture = \"tex.png\", filter = 1 }", "filter"),
        ("{ checker = { cell = 1, even = 1, odd = 0 }, filter = \"nearest\" }", "a texture's setting"),
        ("{ filter = \"nearest\" }", "takes `checker` or `texture`"),
        ("{ texture = \"tex.png\", wrap = \"clamp\" }", "unknown variant `wrap`"),
    ] {
        match filter_of(albedo).unwrap_err() {
            Error::Invalid { at: Some(at), message } => {
                assert_eq!(at.line, Some(2), "{albedo}: {message}");
                assert!(message.contains(want), "{albedo}: {message}");
            }
            other => panic!("{albedo}: {other:?}"),
        }
    }
    // The filter is part of the scene's fingerprint (crops of different filters do not merge).
    let fp = |albedo: &str| {
        std::fs::write(&scene, text(albedo)).unwrap();
        load_scene(&scene, &[]).unwrap().fingerprint()
    };
    assert_ne!(fp("{ texture = \"tex.png\", filter = \"nearest\" }"), fp("{ texture = \"tex.png\" }"));
    assert_eq!(fp("{ texture = \"tex.png\", filter = \"bilinear\" }"), fp("{ texture = \"tex.png\" }"));
}
