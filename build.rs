//! Links Intel Embree 3 when the `embree` feature is on (the default).
//!
//! Debian ships `libembree3.so` without a pkg-config file, so the library is looked
//! for directly: `EMBREE_LIB_DIR` (the directory holding `libembree3.so`), then
//! `EMBREE_DIR/lib` and `EMBREE_DIR/lib64` (an install prefix), then the usual
//! system directories. A missing library fails the build with the package to install
//! instead of an obscure linker error. No libclang is needed: the bindings are
//! committed (`vendor-bindings/`).

use std::env;
use std::path::{Path, PathBuf};

const LIB_NAMES: &[&str] = &["libembree3.so", "libembree3.so.3", "libembree3.a", "libembree3.dylib", "embree3.lib"];

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-env-changed=EMBREE_DIR");
    println!("cargo:rerun-if-env-changed=EMBREE_LIB_DIR");
    link_test_rpath();
    if env::var_os("CARGO_FEATURE_EMBREE").is_none() {
        return;
    }

    let mut overrides: Vec<PathBuf> = Vec::new();
    if let Some(dir) = env::var_os("EMBREE_LIB_DIR") {
        overrides.push(dir.into());
    }
    if let Some(prefix) = env::var_os("EMBREE_DIR") {
        let prefix = PathBuf::from(prefix);
        overrides.push(prefix.join("lib"));
        overrides.push(prefix.join("lib64"));
    }
    let arch = env::var("CARGO_CFG_TARGET_ARCH").unwrap_or_default();
    let multiarch = format!("/usr/lib/{arch}-linux-gnu");
    let system: Vec<PathBuf> = [multiarch.as_str(), "/usr/lib", "/usr/lib64", "/usr/local/lib", "/usr/local/lib64", "/opt/homebrew/lib"]
        .iter()
        .map(PathBuf::from)
        .collect();

    let has_lib = |dir: &Path| LIB_NAMES.iter().any(|n| dir.join(n).is_file());
    if let Some(dir) = overrides.iter().find(|d| has_lib(d)) {
        // A private install: link it and let the binaries find it at run time.
        println!("cargo:rustc-link-search=native={}", dir.display());
        if env::var("CARGO_CFG_TARGET_OS").as_deref() != Ok("windows") {
            println!("cargo:rustc-link-arg=-Wl,-rpath,{}", dir.display());
        }
    } else if !overrides.is_empty() {
        fail(&format!(
            "EMBREE_LIB_DIR / EMBREE_DIR is set but no libembree3 was found in {}",
            overrides.iter().map(|d| d.display().to_string()).collect::<Vec<_>>().join(", ")
        ));
    } else if !system.iter().any(|d| has_lib(d)) {
        fail(&format!(
            "Intel Embree 3 (libembree3) was not found in {}",
            system.iter().map(|d| d.display().to_string()).collect::<Vec<_>>().join(", ")
        ));
    }
    println!("cargo:rustc-link-lib=embree3");
}

fn fail(what: &str) -> ! {
    eprintln!("error: {what}.");
    eprintln!("  staa's default `embree` feature needs Embree 3.13 (headers are not needed).");
    eprintln!("  On Debian/Ubuntu:  apt-get install libembree-dev");
    eprintln!("  Elsewhere: set EMBREE_DIR to the install prefix or EMBREE_LIB_DIR to the directory");
    eprintln!("  holding libembree3.so, or build without Embree: cargo build --no-default-features");
    std::process::exit(1);
}

/// Lets integration tests find the OpenEXR reference libraries.
fn link_test_rpath() {
    // tests/exr_roundtrip.rs links the OpenEXR reference library through the
    // dev-dependency `openexr-sys`, which installs its shared libraries into
    // `target/<profile>/lib` and leaves the executables without an rpath. Integration
    // test executables live in `target/<profile>/deps/`, so `$ORIGIN/../lib` finds
    // them however the test is started (cargo, a debugger, a CI runner). Only
    // `tests/` targets get this; the `staa` binary and the library are unaffected.
    // (The bundled libraries carry their own `$ORIGIN/../lib` runpath, so their
    // dependencies on each other resolve too.) See `.ci/openexr.md`.
    match env::var("CARGO_CFG_TARGET_OS").as_deref() {
        Ok("linux") | Ok("freebsd") => {
            println!("cargo:rustc-link-arg-tests=-Wl,-rpath,$ORIGIN/../lib")
        }
        Ok("macos") => println!("cargo:rustc-link-arg-tests=-Wl,-rpath,@loader_path/../lib"),
        _ => {}
    }
}
