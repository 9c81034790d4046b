fn main() {
    if std::env::var_os("CARGO_FEATURE_EMBREE").is_some() {
        println!("cargo:rustc-link-lib=embree3");
    }

    // tests/exr_roundtrip.rs links the OpenEXR reference library through the
    // dev-dependency `openexr-sys`, which installs its shared libraries into
    // `target/<profile>/lib` and leaves the executables without an rpath. Integration
    // test executables live in `target/<profile>/deps/`, so `$ORIGIN/../lib` finds
    // them however the test is started (cargo, a debugger, a CI runner). Only
    // `tests/` targets get this; the `staa` binary and the library are unaffected.
    // (The bundled libraries carry their own `$ORIGIN/../lib` runpath, so their
    // dependencies on each other resolve too.) See `.ci/openexr.md`.
    match std::env::var("CARGO_CFG_TARGET_OS").as_deref() {
        Ok("linux") | Ok("freebsd") => {
            println!("cargo:rustc-link-arg-tests=-Wl,-rpath,$ORIGIN/../lib")
        }
        Ok("macos") => println!("cargo:rustc-link-arg-tests=-Wl,-rpath,@loader_path/../lib"),
        _ => {}
    }
}
