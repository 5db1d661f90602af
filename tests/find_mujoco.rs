//! The build's MuJoCo discovery (scripts/find-mujoco.py, which mujoco-rs runs as its pkg-config and
//! build.rs runs for the rpath): each place it looks, what it refuses, and what it tells the user.
//! Fetching from PyPI is switched off here (PARTGRASP_MUJOCO_NO_FETCH=1) so every case is offline.

mod common;

use std::path::Path;
use std::process::{Command, Output};

/// The finder with a clean environment: no linking dir, `cache` as the project's cache, no fetching,
/// and `python_path` (a fake site-packages) ahead of the interpreter's own.
fn finder(cache: &Path, python_path: Option<&Path>, args: &[&str]) -> Command {
    let mut cmd = Command::new("python3");
    cmd.arg(common::root().join("scripts/find-mujoco.py"))
        .args(args)
        .env_remove("MUJOCO_DYNAMIC_LINK_DIR")
        .env("PARTGRASP_CACHE_DIR", cache)
        .env("PARTGRASP_MUJOCO_NO_FETCH", "1");
    if let Some(p) = python_path {
        cmd.env("PYTHONPATH", p);
    }
    cmd
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A fake installed Python package `mujoco` of `version` in `site`, holding `library` if given.
fn fake_python_package(site: &Path, version: &str, library: Option<&Path>) {
    let package = site.join("mujoco");
    std::fs::create_dir_all(&package).unwrap();
    std::fs::write(package.join("__init__.py"), "").unwrap();
    let info = site.join(format!("mujoco-{version}.dist-info"));
    std::fs::create_dir_all(&info).unwrap();
    std::fs::write(
        info.join("METADATA"),
        format!("Metadata-Version: 2.1\nName: mujoco\nVersion: {version}\n"),
    )
    .unwrap();
    if let Some(lib) = library {
        std::fs::copy(lib, package.join("libmujoco.so.3.17.0")).unwrap();
    }
}

#[test]
fn a_linking_dir_holding_another_version_is_refused_naming_what_it_found() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("libmujoco.so.3.16.0"), b"").unwrap();
    let out = finder(dir.path(), None, &["--libdir"])
        .env("MUJOCO_DYNAMIC_LINK_DIR", dir.path())
        .output()
        .unwrap();
    assert!(!out.status.success());
    let e = stderr(&out);
    assert!(e.contains("MUJOCO_DYNAMIC_LINK_DIR"), "{e}");
    assert!(e.contains("libmujoco.so.3.16.0"), "{e}");
    assert!(e.contains("cargo build --no-default-features"), "{e}");
}

#[test]
fn a_file_that_is_not_the_library_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("libmujoco.so"), b"not a shared library").unwrap();
    let out = finder(dir.path(), None, &[])
        .env("MUJOCO_DYNAMIC_LINK_DIR", dir.path())
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(stderr(&out).contains("does not load"), "{}", stderr(&out));
}

#[test]
fn a_relative_linking_dir_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = finder(dir.path(), None, &[])
        .env("MUJOCO_DYNAMIC_LINK_DIR", "relative/lib")
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(
        stderr(&out).contains("not an absolute path"),
        "{}",
        stderr(&out)
    );
}

/// Nothing anywhere: every place is named, in order, with the way out.
#[test]
fn with_no_mujoco_anywhere_the_error_names_each_place_tried() {
    let (cache, site) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    fake_python_package(site.path(), "3.2.0", None);
    let out = finder(cache.path(), Some(site.path()), &["--libdir"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let e = stderr(&out);
    let places = [
        "MUJOCO_DYNAMIC_LINK_DIR: not set",
        "the cache: no libmujoco.so",
        "the installed Python package `mujoco` is 3.2.0, not 3.17.0",
        "fetching is off",
    ];
    let at: Vec<usize> = places
        .iter()
        .map(|p| {
            e.find(p)
                .unwrap_or_else(|| panic!("{p:?} missing from:\n{e}"))
        })
        .collect();
    assert!(at.windows(2).all(|w| w[0] < w[1]), "out of order:\n{e}");
    assert!(e.contains("--no-default-features"), "{e}");
}

/// Another package asked of this pkg-config goes to the system's, never answered as MuJoCo.
#[test]
fn other_packages_are_not_answered_as_mujoco() {
    let cache = tempfile::tempdir().unwrap();
    let out = finder(
        cache.path(),
        None,
        &["--libs", "partgrasp-no-such-package-anywhere"],
    )
    .output()
    .unwrap();
    assert!(!out.status.success());
    assert!(!String::from_utf8_lossy(&out.stdout).contains("mujoco"));
}

/// With the library at hand (the build found it): an installed Python package of the right version
/// fills an empty cache, and the answers to mujoco-rs's pkg-config probe point at it.
#[cfg(feature = "mujoco")]
#[test]
fn an_installed_python_package_fills_an_empty_cache_and_answers_pkg_config() {
    let found = Command::new("python3")
        .arg(common::root().join("scripts/find-mujoco.py"))
        .arg("--libdir")
        .output()
        .unwrap();
    assert!(found.status.success(), "{}", stderr(&found));
    let real = Path::new(String::from_utf8_lossy(&found.stdout).trim()).join("libmujoco.so");
    let (cache, site) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    fake_python_package(site.path(), "3.17.0", Some(&real));
    let probe = [
        "--libs",
        "--cflags",
        "mujoco",
        "mujoco >= 3.17.0",
        "mujoco <= 3.17.0",
    ];
    let out = finder(cache.path(), Some(site.path()), &probe)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let libs = String::from_utf8_lossy(&out.stdout).trim().to_string();
    let dir = cache.path().join("mujoco-3.17.0/lib");
    assert_eq!(libs, format!("-L{} -lmujoco", dir.display()));
    assert!(std::fs::symlink_metadata(dir.join("libmujoco.so"))
        .unwrap()
        .file_type()
        .is_symlink());
    // The cache now answers on its own, without the package.
    let out = finder(cache.path(), None, &["--modversion", "mujoco"])
        .output()
        .unwrap();
    assert_eq!(String::from_utf8_lossy(&out.stdout).trim(), "3.17.0");
}
