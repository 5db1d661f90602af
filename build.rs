//! With the `mujoco` feature (on by default), finds MuJoCo 3.17.0's shared library and bakes its directory
//! into every binary, test and bench as an rpath, so they load `libmujoco.so` without `LD_LIBRARY_PATH`
//! (`[env]` in .cargo/config.toml reaches build scripts and rustc, not the test processes cargo starts).
//!
//! The discovery itself — MUJOCO_DYNAMIC_LINK_DIR, the project's cache, an installed Python `mujoco`,
//! else PyPI's wheel through pip — is `scripts/find-mujoco.py`, the one implementation: mujoco-rs's build
//! script runs it as its pkg-config (see .cargo/config.toml) to link, and this one runs it for the rpath.
use std::process::Command;

const FINDER: &str = "scripts/find-mujoco.py";

fn main() {
    println!("cargo::rerun-if-changed=build.rs");
    println!("cargo::rerun-if-changed={FINDER}");
    for var in [
        "MUJOCO_DYNAMIC_LINK_DIR",
        "PARTGRASP_CACHE_DIR",
        "XDG_CACHE_HOME",
        "HOME",
    ] {
        println!("cargo::rerun-if-env-changed={var}");
    }
    if std::env::var_os("CARGO_FEATURE_MUJOCO").is_none() {
        return;
    }
    match Command::new("python3").arg(FINDER).arg("--libdir").output() {
        Ok(out) if out.status.success() => {
            let dir = String::from_utf8_lossy(&out.stdout).trim().to_string();
            println!("cargo::rustc-link-search=native={dir}");
            println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
            println!("cargo::rerun-if-changed={dir}/libmujoco.so");
        }
        Ok(out) => {
            for line in String::from_utf8_lossy(&out.stderr).lines() {
                println!("cargo::error={line}");
            }
        }
        Err(e) => println!(
            "cargo::error=the `mujoco` feature (on by default) needs python3 to find MuJoCo 3.17.0 \
             ({e}); set MUJOCO_DYNAMIC_LINK_DIR, or build the rapier-only binary with \
             `cargo build --no-default-features`"
        ),
    }
}
