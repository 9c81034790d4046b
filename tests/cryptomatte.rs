//! `--aov cryptomatte` end to end: the ranks sum to alpha, a matte decoded the way a
//! compositor decodes it (manifest name → ID → ranks) equals the object's coverage
//! rendered alone, the OpenEXR reference library reads the file and its attributes,
//! and a stochastic matte converges to the analytic one.

use staa::output::cryptomatte::{matte, CryptoId, Manifest};
use staa::output::{read_exr, AttrValue, Image};
use std::path::{Path, PathBuf};
use std::process::Command;

fn staa() -> Command {
    Command::new(env!("CARGO_BIN_EXE_staa"))
}

/// The render settings and camera of the test scene. Adaptive refinement is off:
/// it places extra samples by the neighbourhood's contrast, so an object rendered
/// alone would be sampled elsewhere than among the others.
const HEADER: &str = "[render]\nwidth = 40\nheight = 24\nvisibility_samples = 4\nshading_samples = 1\n\
    visibility_adaptive = 0\nshading_adaptive = 0\n\
    pixel_filter = { type = \"gaussian\", width = 2 }\n\
    [camera]\nposition = [0, 0, 6]\nlook_at = [0, 0, 0]\n";

/// Three quads, motion-blurred, that nothing hides (`left` and `right` move,
/// `right` turns, `middle` slides up), and a wide `back` quad behind them all.
const OBJECTS: [(&str, &str); 4] = [
    ("left", "shape = { quad = { size = [1, 1.5] } }\n\
        [[objects.keys]]\ntime = 0\ntranslate = [-3, 0, 0]\n[[objects.keys]]\ntime = 1\ntranslate = [-2, 0.5, 0]\n"),
    ("right", "shape = { quad = { size = [1.5, 1] } }\nmotion_segments = 4\n\
        [[objects.keys]]\ntime = 0\ntranslate = [2, 0, 0]\n\
        [[objects.keys]]\ntime = 1\ntranslate = [2, 0, 0]\nrotate = { axis = [0, 0, 1], angle = 90 }\n"),
    ("middle", "shape = { quad = { size = [0.8, 0.8] } }\n\
        [[objects.keys]]\ntime = 0\ntranslate = [0, -1, 1]\n[[objects.keys]]\ntime = 1\ntranslate = [0, 1, 1]\n"),
    ("back", "shape = { quad = { size = [6, 1] } }\ntranslate = [0, -0.25, -2]\n"),
];

/// The scene with the objects `keep` names.
fn scene_of(keep: &[&str]) -> String {
    let mut s = HEADER.to_string();
    for (name, body) in OBJECTS.iter().filter(|(n, _)| keep.contains(n)) {
        s += &format!("[[objects]]\nname = \"{name}\"\nmaterial = {{ albedo = 0.5 }}\n{body}");
    }
    s
}

const ALL: [&str; 4] = ["left", "right", "middle", "back"];

fn write_scene(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn render(scene: &Path, out: &Path, extra: &[&str]) -> Image {
    let o = staa().arg("render").arg(scene).arg("-o").arg(out).arg("--quiet").args(extra).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    read_exr(out).unwrap()
}

fn channel<'a>(im: &'a Image, name: &str) -> &'a [f32] {
    &im.channels.iter().find(|c| c.name == name).unwrap_or_else(|| panic!("no channel {name}")).data
}

/// The pixel's values of layer `ty` in channel order (`<ty>00.R`, `.G`, `.B`, `.A`, …).
fn layer_values(im: &Image, ty: &str, ranks: usize, pixel: usize) -> Vec<f32> {
    (0..ranks.div_ceil(2))
        .flat_map(|g| ["R", "G", "B", "A"].map(|c| channel(im, &format!("{ty}{g:02}.{c}"))[pixel]))
        .collect()
}

fn text_attr<'a>(im: &'a Image, suffix: &str) -> Vec<(&'a str, &'a str)> {
    im.attributes
        .iter()
        .filter_map(|(k, v)| match v {
            AttrValue::Text(t) if k.starts_with("cryptomatte/") && k.ends_with(suffix) => Some((k.as_str(), t.as_str())),
            _ => None,
        })
        .collect()
}

/// The manifest of the layer called `ty`, as a compositor finds it.
fn manifest(im: &Image, ty: &str) -> Manifest {
    let (key, _) = text_attr(im, "/name").into_iter().find(|(_, v)| *v == ty).expect("layer name attribute");
    let key = key.trim_end_matches("/name");
    let (_, json) = text_attr(im, "/manifest").into_iter().find(|(k, _)| k.starts_with(key)).expect("manifest");
    Manifest::from_json(json).unwrap()
}

#[test]
fn ranks_sum_to_alpha_and_a_decoded_matte_is_the_object_alone() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scene = write_scene(d, "s.toml", &scene_of(&ALL));
    for ranks in [6usize, 2] {
        let set = format!("output.cryptomatte_ranks={ranks}");
        let im = render(&scene, &d.join("c.exr"), &["--aov", "cryptomatte,cryptomatte_material", "--set", &set]);
        let alpha = channel(&im, "A");
        let (mut checked, mut overlapping) = (0, 0);
        for (p, &a) in alpha.iter().enumerate() {
            let v = layer_values(&im, "CryptoObject", ranks, p);
            let present = v.chunks(2).filter(|r| r[1] != 0.0).count();
            overlapping += (present >= 2) as usize;
            // At most four objects meet anywhere: with 6 ranks every pixel holds all
            // of them; with 2, the pixels where fewer than 2 appear.
            if present < ranks || ranks >= 3 {
                let sum: f32 = v.chunks(2).map(|r| r[1]).sum();
                assert!((sum - a).abs() <= 2e-6 * (1.0 + a.abs()), "pixel {p}: ranks sum {sum}, alpha {a}");
                checked += 1;
            }
            // Ranked by coverage, largest first.
            let covs: Vec<f32> = v.chunks(2).map(|r| r[1]).collect();
            assert!(covs.windows(2).all(|w| w[0] >= w[1]), "pixel {p}: {covs:?}");
        }
        assert!(checked > 100 && overlapping > 10, "{checked} pixels checked, {overlapping} with two objects");
        // Materials: every object has its own inline material here.
        let m = manifest(&im, "CryptoMaterial");
        assert_eq!(m.len(), 4);
        assert!(m.get("middle.material").is_some());
    }

    // Each matte decoded through the manifest equals the coverage of the object
    // rendered alone, for the objects nothing hides.
    let im = render(&scene, &d.join("c.exr"), &["--aov", "cryptomatte"]);
    let m = manifest(&im, "CryptoObject");
    assert_eq!(m.len(), 4);
    for name in ["left", "right", "middle"] {
        let id: CryptoId = m.get(name).unwrap();
        assert_eq!(id.bits(), CryptoId::of_name(name).bits());
        let a = render(&write_scene(d, "alone.toml", &scene_of(&[name])), &d.join("alone.exr"), &[]);
        let alpha = channel(&a, "A");
        let mut compared = 0;
        for (p, &a) in alpha.iter().enumerate() {
            let got = matte(&layer_values(&im, "CryptoObject", 6, p), id);
            assert!((got - a).abs() <= 2e-6, "{name} pixel {p}: matte {got}, alone {a}");
            compared += (a > 0.0) as usize;
        }
        assert!(compared > 20, "{name}: only {compared} covered pixels");
    }
}

#[test]
fn the_openexr_reference_library_reads_the_layers_and_attributes() {
    let probe = Command::new("python3").args(["-c", "import OpenEXR, numpy"]).output();
    if !probe.is_ok_and(|o| o.status.success()) {
        eprintln!("skipped: python3 with the OpenEXR and numpy modules is not available");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let scene = write_scene(dir.path(), "s.toml", &scene_of(&ALL));
    let out = dir.path().join("c.exr");
    render(&scene, &out, &["--aov", "cryptomatte"]);
    let script = r#"
import sys, json, struct, OpenEXR, numpy as np
f = OpenEXR.File(sys.argv[1])
h = f.header()
keys = [k[len("cryptomatte/"):-len("/name")] for k in h if k.startswith("cryptomatte/") and k.endswith("/name")]
assert len(keys) == 1, keys
k = keys[0]
assert h["cryptomatte/%s/name" % k] == "CryptoObject"
assert h["cryptomatte/%s/hash" % k] == "MurmurHash3_32"
assert h["cryptomatte/%s/conversion" % k] == "uint32_to_float32"
man = json.loads(h["cryptomatte/%s/manifest" % k])
ch = f.channels()
layers = sorted(n for n in ch if n.startswith("CryptoObject"))
assert layers == ["CryptoObject00", "CryptoObject01", "CryptoObject02"], layers
px = [np.asarray(ch[n].pixels, dtype=np.float32) for n in layers]
a = np.asarray(ch["RGBA"].pixels)[..., 3]
ranks = np.concatenate([p[..., [1, 3]] for p in px], axis=-1)
assert np.allclose(ranks.sum(axis=-1), a, atol=1e-5)
left = struct.unpack("<f", bytes.fromhex(man["left"])[::-1])[0]
ids = np.concatenate([p[..., [0, 2]] for p in px], axis=-1)
m = np.where(ids == np.float32(left), ranks, 0).sum(axis=-1)
assert m.max() > 0.5, m.max()
print("ok", len(man))
"#;
    let o = Command::new("python3").args(["-c", script]).arg(&out).output().unwrap();
    assert!(o.status.success(), "{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("ok 4"));
}

#[test]
fn a_stochastic_matte_converges_to_the_analytic_one() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let text = scene_of(&ALL).replace("pixel_filter = { type = \"gaussian\", width = 2 }", "pixel_filter = { type = \"box\", width = 1 }");
    let scene = write_scene(d, "s.toml", &text);
    let reference = render(&scene, &d.join("a.exr"), &["--aov", "cryptomatte", "--set", "render.visibility_samples=256"]);
    let ids: Vec<CryptoId> = ALL.map(CryptoId::of_name).to_vec();
    let error = |spp: &str| -> f64 {
        let im = render(&scene, &d.join(format!("s{spp}.exr")), &["--aov", "cryptomatte", "--method", "stochastic", "--spp", spp]);
        let mut e = 0.0;
        for p in 0..im.width * im.height {
            let (a, b) = (layer_values(&reference, "CryptoObject", 6, p), layer_values(&im, "CryptoObject", 6, p));
            for &id in &ids {
                e += (matte(&a, id) as f64 - matte(&b, id) as f64).abs();
            }
        }
        e / (im.width * im.height) as f64
    };
    let (coarse, fine) = (error("4"), error("256"));
    eprintln!("mean absolute matte error against analytic (256 visibility samples): {coarse} at 4 spp, {fine} at 256 spp");
    assert!(fine < coarse / 4.0 && fine < 2e-3, "mean matte error {coarse} at 4 spp, {fine} at 256 spp");
}
