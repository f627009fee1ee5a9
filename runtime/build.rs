//! Builds the wasm guest (../guest-sdk) and hands its path to the crate.
//!
//! The guest is a separate workspace with its own Cargo.lock (it holds the version pins
//! RustPython needs on this toolchain), always built in release with fat LTO: a debug
//! RustPython is many times slower and the tests run it a lot.

use std::env;
use std::path::{Path, PathBuf};
use std::process::Command;

use sha2::{Digest, Sha256};

fn main() {
    let manifest_dir = PathBuf::from(env::var("CARGO_MANIFEST_DIR").unwrap());
    let guest = manifest_dir.join("../guest-sdk");
    for f in [
        "Cargo.toml",
        "Cargo.lock",
        "src",
        "interval/Cargo.toml",
        "interval/src",
    ] {
        println!("cargo:rerun-if-changed={}", guest.join(f).display());
    }
    // The guest compiles in the lowering and the IR (with its math library).
    for dir in [
        "../lower/src",
        "../lower/Cargo.toml",
        "../ir/src",
        "../ir/Cargo.toml",
    ] {
        println!(
            "cargo:rerun-if-changed={}",
            manifest_dir.join(dir).display()
        );
    }
    println!("cargo:rerun-if-env-changed=STPR_GUEST_WASM");
    println!("cargo:rerun-if-env-changed=STPR_INTERVAL_WASM");

    // Prebuilt guests can be supplied (packaging, or a machine without the target).
    if let (Ok(path), Ok(interval)) = (env::var("STPR_GUEST_WASM"), env::var("STPR_INTERVAL_WASM"))
    {
        // Their digests are taken here: rerun when they change.
        println!("cargo:rerun-if-changed={path}");
        println!("cargo:rerun-if-changed={interval}");
        hand_over(Path::new(&path), Path::new(&interval));
        return;
    }

    // The guest's target dir sits beside the host's so that `cargo clean -p` of the host
    // never throws away the slow RustPython build.
    let out_dir = PathBuf::from(env::var("OUT_DIR").unwrap());
    let target_dir = out_dir
        .ancestors()
        .find(|p| p.file_name().is_some_and(|n| n == "target"))
        .map(|t| t.join("guest"))
        .unwrap_or_else(|| manifest_dir.join("../target/guest"));

    let cargo = env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut cmd = Command::new(cargo);
    cmd.current_dir(&guest)
        .args([
            "build",
            // Both guests: the Python one and the interval evaluator.
            "--workspace",
            "--locked",
            "--release",
            "--ignore-rust-version",
            "--target",
            "wasm32-wasip1",
            "--target-dir",
        ])
        .arg(&target_dir);
    // The host's flags and target must not leak into the wasm build.
    for var in [
        "RUSTFLAGS",
        "CARGO_ENCODED_RUSTFLAGS",
        "CARGO_TARGET_DIR",
        "CARGO_BUILD_TARGET",
        "CARGO_BUILD_RUSTFLAGS",
        "CARGO_PROFILE_RELEASE_DEBUG",
    ] {
        cmd.env_remove(var);
    }
    let status = cmd
        .status()
        .expect("could not run cargo for the wasm guest");
    if !status.success() {
        panic!(
            "building the wasm guest (guest-sdk) failed. If the error above says \
             \"can't find crate for `core`\", install the target first: \
             `rustup target add wasm32-wasip1`"
        );
    }
    let wasm = target_dir.join("wasm32-wasip1/release/stpr_guest.wasm");
    let interval = target_dir.join("wasm32-wasip1/release/stpr_interval_guest.wasm");
    hand_over(&wasm, &interval);
}

/// The guests for the crate, with their sha256 digests (part of the artifact cache's
/// keys; hashing the 13 MiB guest at every start cost ~10 ms). The bytes hashed are
/// copied into OUT_DIR and that copy is what the crate embeds: the digest can never
/// describe other bytes (a guest rebuilt into a shared target dir without this script
/// rerunning, or a relative prebuilt path read from another directory).
fn hand_over(guest: &Path, interval: &Path) {
    let out = PathBuf::from(env::var("OUT_DIR").unwrap());
    for (name, path) in [("GUEST", guest), ("INTERVAL", interval)] {
        let bytes = std::fs::read(path)
            .unwrap_or_else(|e| panic!("reading the built guest {}: {e}", path.display()));
        let digest: String = Sha256::digest(&bytes)
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect();
        let copy = out.join(format!("{}.wasm", name.to_lowercase()));
        std::fs::write(&copy, &bytes).unwrap_or_else(|e| panic!("writing {}: {e}", copy.display()));
        println!("cargo:rustc-env=STPR_{name}_WASM_PATH={}", copy.display());
        println!("cargo:rustc-env=STPR_{name}_WASM_SHA256={digest}");
    }
}
