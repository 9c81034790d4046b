//! Shadow rays only where a caster can occlude (`render::shadow_plan`): the skipped
//! rays change nothing (the image is bit for bit the one with every ray cast), a
//! lone plane casts none, and a real shadow is still cast and seen.

use staa::accel;
use staa::render::counters::AnalyticCounters;
use staa::render::{self, Frame, RenderOptions};
use staa::scene::{load_scene_str, AccelKind, Scene};
use std::path::{Path, PathBuf};

fn scene(text: &str, accel: AccelKind) -> Scene {
    let mut s = load_scene_str(Path::new("inline.toml"), text, &[]).unwrap_or_else(|e| panic!("{e}"));
    s.settings.accel = accel;
    s
}

fn accels() -> Vec<AccelKind> {
    let mut v = vec![AccelKind::Bvh, AccelKind::BruteForce];
    if cfg!(feature = "embree") {
        v.push(AccelKind::Embree);
    }
    v
}

fn render(s: &Scene, shortcuts: bool) -> (Frame, AnalyticCounters) {
    let a = accel::build_with(s, s.settings.accel, shortcuts).unwrap();
    let out = render::render(s, a.as_ref(), &RenderOptions { shortcuts, threads: Some(2), ..RenderOptions::default() }).unwrap();
    let c = out.stats.counters.analytic().expect("analytic").clone();
    (out.frame, c)
}

fn bits(f: &Frame) -> Vec<u32> {
    ["R", "G", "B", "A"].iter().flat_map(|c| f.channel(c).unwrap().iter().map(|v| v.to_bits())).collect()
}

const HEAD: &str = r#"
[render]
width = 48
height = 48
method = "analytic"
visibility_samples = 4
shading_samples = 2
[camera]
fov = 53.13010235415598
position = [0, 0, 4]
"#;

/// A 3 × 3 plane at z = 0 (render z = -4, axis-planar) sliding in y, with
/// `lights` and `extra` objects.
fn plane_scene(lights: &str, extra: &str) -> String {
    format!(
        "{HEAD}[[objects]]\nname = \"plane\"\nshape = {{ quad = {{ size = [3, 3] }} }}\nmaterial = {{ albedo = 0.8 }}\n\
         [[objects.keys]]\ntime = 0\ntranslate = [0, 0.3, 0]\n[[objects.keys]]\ntime = 1\ntranslate = [0, -0.3, 0]\n\
         {extra}{lights}"
    )
}

const SUN: &str = "[[lights]]\ntype = \"sun\"\ndirection = [0.3, 0.2, 1]\nirradiance = 3\n";
const SPOT: &str = "[[lights]]\ntype = \"spot\"\nposition = [0.2, 0, 2]\naxis = [0, 0, -1]\nhalf_angle = 40\nintensity = 20\n";
const BALL: &str = "[[objects]]\nname = \"ball\"\nshape = { sphere = { radius = 0.4, rings = 12, sectors = 24 } }\n\
                    translate = [0, 0, 0.8]\nmaterial = { albedo = 0.5 }\n";

#[test]
fn a_lone_plane_casts_no_shadow_ray_and_its_image_is_unchanged() {
    for acc in accels() {
        for lights in [SUN.to_string(), format!("{SUN}{SPOT}")] {
            let s = scene(&plane_scene(&lights, ""), acc);
            let (on, c_on) = render(&s, true);
            let (off, c_off) = render(&s, false);
            assert_eq!(c_on.shadow_rays_cast, 0, "{acc:?}: {c_on:?}");
            assert!(c_on.shadow_rays_skipped > 0);
            assert_eq!(c_off.shadow_rays_skipped, 0);
            assert!(c_off.shadow_rays_cast > 0);
            assert!(bits(&on) == bits(&off), "{acc:?}: the skipped rays changed the image");
        }
    }
}

#[test]
fn a_ball_above_the_plane_still_shadows_it() {
    for acc in accels() {
        let s = scene(&plane_scene(SUN, BALL), acc);
        let (on, c) = render(&s, true);
        let (off, _) = render(&s, false);
        assert!(bits(&on) == bits(&off), "{acc:?}: the skipped rays changed the image");
        // The plane's rays may meet the ball: cast. The ball's rays never go down to
        // the plane, and the ball (a UV sphere, convex at every time) cannot shadow
        // its own lit side: skipped, and the image is bit for bit the same.
        assert!(c.shadow_rays_cast > 0 && c.shadow_rays_skipped > 0, "{c:?}");
        // The shadow is in the image: some plane pixels are far darker than lit.
        let r = on.channel("R").unwrap();
        let lit = 0.8 * 3.0 / std::f32::consts::PI * (1.0 / (0.3f32 * 0.3 + 0.2 * 0.2 + 1.0).sqrt());
        let dark = r.iter().filter(|&&v| v > 0.0 && v < 0.5 * lit).count();
        assert!(dark > 20, "{dark} shadowed pixels (lit {lit})");
    }
}

#[test]
fn a_caster_behind_the_receiver_is_skipped_and_one_in_front_is_not() {
    // A backdrop behind the plane (render z = -5): the plane's rays towards the sun
    // (+z) can never reach it, and the plane does not shadow itself, so the plane
    // casts none; the backdrop's rays may meet the plane: cast. A tilted backdrop
    // (not axis-planar) changes nothing for the plane.
    for tilt in ["", "rotate = { axis = [1, 0, 0], angle = 10 }\n"] {
        let back = format!(
            "[[objects]]\nname = \"back\"\nshape = {{ quad = {{ size = [8, 8] }} }}\ntranslate = [0, 0, -1]\n{tilt}material = {{ albedo = 0.5 }}\n"
        );
        let s = scene(&plane_scene(SUN, &back), AccelKind::Bvh);
        let (on, c) = render(&s, true);
        let (off, c_off) = render(&s, false);
        assert!(bits(&on) == bits(&off), "the skipped rays changed the image");
        assert!(c.shadow_rays_skipped > 0 && c.shadow_rays_cast > 0, "{c:?}");
        assert_eq!(c.shadow_rays_skipped + c.shadow_rays_cast, c_off.shadow_rays_cast);
    }
}

#[test]
fn the_paper_scenes_are_unchanged_by_the_skipped_rays() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenes");
    // door_swing at fixed sample counts: its door's quadrature (`ClosedForm::Smooth`)
    // runs over the spans as the solver cuts them, which the other shortcuts (back-face
    // culling, the static path) cut differently at rounding level, and the error
    // target's refinement can turn on such a difference in the last bits.
    for (name, skips, fixed) in [("checker_fall", true, false), ("spot_sweep", true, false), ("door_swing", false, true)] {
        let mut sets: Vec<(String, String)> = [("render.width", "40"), ("render.height", "40")].map(|(k, v)| (k.to_string(), v.to_string())).to_vec();
        if fixed {
            sets.push(("render.target_error".into(), "0".into()));
        }
        let mut s = staa::scene::load_scene(&root.join(format!("{name}.toml")), &sets).unwrap();
        s.settings.accel = AccelKind::Bvh;
        let (on, c) = render(&s, true);
        let (off, _) = render(&s, false);
        assert!(bits(&on) == bits(&off), "{name}: the skipped rays changed the image");
        assert_eq!(c.shadow_rays_cast == 0, skips, "{name}: {c:?}");
    }
}
