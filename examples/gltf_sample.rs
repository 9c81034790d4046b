//! Writes staa's animated glTF sample scene (`staa::scene::gltf::build::sample_scene`)
//! as a `.glb`:
//!
//! ```sh
//! cargo run --release --example gltf_sample -- scenes/turntable.glb
//! staa render scenes/turntable.glb --frames 0-47 -o turntable.####.exr
//! ```

fn main() {
    let Some(path) = std::env::args_os().nth(1) else {
        eprintln!("usage: gltf_sample OUT.glb");
        std::process::exit(2);
    };
    let bytes = staa::scene::gltf::build::sample_scene().to_glb();
    if let Err(e) = std::fs::write(&path, bytes) {
        eprintln!("cannot write {}: {e}", std::path::Path::new(&path).display());
        std::process::exit(1);
    }
}
