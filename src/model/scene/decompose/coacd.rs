//! CoACD 1.0.14 through the C API of the native library PyPI's `coacd` wheel ships (`lib_coacd.so`,
//! MIT licence), loaded at run time with `libloading`: no build step, no Python at run time beyond
//! fetching the wheel once. The Python package itself is only a ctypes wrapper of the same three
//! functions (`CoACD_run`, `CoACD_freeMeshArray`, `CoACD_setLogLevel`); the argument list below follows
//! its `coacd/__init__.py` of 1.0.14 in order.
//!
//! Where the library comes from, in order (the first that loads wins; each failure is reported):
//!   1. `$PARTGRASP_COACD_LIB`, a path to `lib_coacd.so`;
//!   2. the project's cache (`<cache>/coacd-1.0.14/coacd/lib_coacd.so`, see `mesh::cache_dir`);
//!   3. PyPI's `coacd==1.0.14` wheel, fetched with `python3 -m pip download` and unpacked with Python's
//!      `zipfile` into the cache (its version checked in the wheel's METADATA); skipped when
//!      `PARTGRASP_COACD_NO_FETCH=1`.
//!
//! When all fail, the error names each place and says `mesh.decomposer = "vhacd"` needs no library.
//!
//! CoACD runs its MCTS with OpenMP; its output is the same at 1 and 2 threads for a fixed seed (measured
//! in docs/decisions/0006-coacd-and-mesh-twins.md), and calls are serialized here because the library keeps global
//! logger state.

use std::ffi::{c_char, c_int, c_uint};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};

use super::{Decomposer, TriMesh};

pub const VERSION: &str = "1.0.14";
/// CoACD's own default concavity threshold.
pub const DEFAULT_THRESHOLD: f64 = 0.05;
/// CoACD's search seed: fixed, so a decomposition is a function of the geometry and settings.
const SEED: c_uint = 0;

pub struct Coacd {
    pub threshold: f64,
    pub max_pieces: u32,
}

impl Decomposer for Coacd {
    fn key(&self) -> String {
        format!(
            "coacd{VERSION}-t{}-n{}-s{SEED}",
            self.threshold, self.max_pieces
        )
    }

    fn decompose(&self, mesh: &TriMesh) -> std::result::Result<Vec<Vec<[f64; 3]>>, String> {
        let lib = library()?;
        let max_pieces = if self.max_pieces == 0 {
            -1
        } else {
            self.max_pieces as c_int
        };
        lib.run(mesh, self.threshold, max_pieces)
    }
}

#[repr(C)]
struct CMesh {
    vertices: *mut f64,
    vertices_count: u64,
    triangles: *mut c_int,
    triangles_count: u64,
}

#[repr(C)]
struct CMeshArray {
    meshes: *mut CMesh,
    meshes_count: u64,
}

/// `CoACD_run(mesh, threshold, max_convex_hull, preprocess_mode, prep_resolution, sample_resolution,
/// mcts_nodes, mcts_iteration, mcts_max_depth, pca, merge, decimate, max_ch_vertex, extrude,
/// extrude_margin, apx_mode, seed, real_metric)`.
type RunFn = unsafe extern "C" fn(
    *const CMesh,
    f64,
    c_int,
    c_int,
    c_int,
    c_int,
    c_int,
    c_int,
    c_int,
    bool,
    bool,
    bool,
    c_int,
    bool,
    f64,
    c_int,
    c_uint,
    bool,
) -> CMeshArray;
type FreeFn = unsafe extern "C" fn(CMeshArray);
type LogFn = unsafe extern "C" fn(*const c_char);

struct Library {
    run: RunFn,
    free: FreeFn,
    path: PathBuf,
    /// Keeps the functions above valid.
    _lib: libloading::Library,
    /// One decomposition at a time: the library's logger is global.
    lock: Mutex<()>,
}

impl Library {
    fn load(path: &Path) -> std::result::Result<Library, String> {
        // SAFETY: lib_coacd.so's initializers only set up its logger and OpenMP; the symbols are
        // looked up with the signatures of its 1.0.14 C API (coacd/__init__.py).
        unsafe {
            let lib = libloading::Library::new(path).map_err(|e| e.to_string())?;
            let run = *lib
                .get::<RunFn>(b"CoACD_run\0")
                .map_err(|e| e.to_string())?;
            let free = *lib
                .get::<FreeFn>(b"CoACD_freeMeshArray\0")
                .map_err(|e| e.to_string())?;
            let log = *lib
                .get::<LogFn>(b"CoACD_setLogLevel\0")
                .map_err(|e| e.to_string())?;
            // It prints progress to standard output at "info", which would mix into our reports.
            log(c"error".as_ptr());
            Ok(Library {
                run,
                free,
                path: path.to_path_buf(),
                _lib: lib,
                lock: Mutex::new(()),
            })
        }
    }

    fn run(
        &self,
        mesh: &TriMesh,
        threshold: f64,
        max_pieces: c_int,
    ) -> std::result::Result<Vec<Vec<[f64; 3]>>, String> {
        if mesh.triangles.is_empty() {
            return Err("no triangles to decompose".into());
        }
        let mut vertices: Vec<f64> = mesh.vertices.iter().flatten().copied().collect();
        let mut triangles: Vec<c_int> = mesh
            .triangles
            .iter()
            .flatten()
            .map(|&i| i as c_int)
            .collect();
        let input = CMesh {
            vertices: vertices.as_mut_ptr(),
            vertices_count: mesh.vertices.len() as u64,
            triangles: triangles.as_mut_ptr(),
            triangles_count: mesh.triangles.len() as u64,
        };
        let _guard = self.lock.lock().unwrap_or_else(|p| p.into_inner());
        // SAFETY: `input` points into `vertices`/`triangles`, alive for the call; the library copies
        // them. The arguments are the Python package's defaults except threshold, max_convex_hull and
        // the seed: preprocess "auto" (0), prep_resolution 50, sample_resolution 2000, MCTS 20 nodes,
        // 150 iterations, depth 3, no PCA, merge on, no decimation (decimating the hulls to 128
        // vertices cut 19 % of a faceted mug body's volume, 17.7 mm off its rim), no extrusion,
        // convex-hull approximation (0), real_metric off.
        let array = unsafe {
            (self.run)(
                &input, threshold, max_pieces, 0, 50, 2000, 20, 150, 3, false, true, false, 256,
                false, 0.01, 0, SEED, false,
            )
        };
        let mut pieces = Vec::with_capacity(array.meshes_count as usize);
        for i in 0..array.meshes_count as usize {
            // SAFETY: the library returned `meshes_count` meshes, each with `vertices_count` points;
            // they are copied out before the array is freed below.
            let piece = unsafe {
                let m = &*array.meshes.add(i);
                std::slice::from_raw_parts(m.vertices, 3 * m.vertices_count as usize)
                    .chunks_exact(3)
                    .map(|p| [p[0], p[1], p[2]])
                    .collect()
            };
            pieces.push(piece);
        }
        // SAFETY: the array came from CoACD_run and is freed once.
        unsafe { (self.free)(array) };
        Ok(pieces)
    }
}

static LIBRARY: OnceLock<std::result::Result<Library, String>> = OnceLock::new();

fn library() -> std::result::Result<&'static Library, String> {
    LIBRARY
        .get_or_init(locate)
        .as_ref()
        .map_err(|why| why.clone())
}

/// Where the loaded library lives (for `objects check` and the run manifest), or why none loads.
pub fn library_path() -> std::result::Result<PathBuf, String> {
    library().map(|l| l.path.clone())
}

fn cached_path(cache: &Path) -> PathBuf {
    cache
        .join(format!("coacd-{VERSION}"))
        .join("coacd")
        .join("lib_coacd.so")
}

fn locate() -> std::result::Result<Library, String> {
    let mut tried = Vec::new();
    if let Some(p) = std::env::var_os("PARTGRASP_COACD_LIB").filter(|v| !v.is_empty()) {
        let p = PathBuf::from(p);
        match Library::load(&p) {
            Ok(l) => return Ok(l),
            Err(e) => tried.push(format!("$PARTGRASP_COACD_LIB {}: {e}", p.display())),
        }
    }
    let Some(cache) = crate::model::scene::mesh::cache_dir() else {
        tried.push("the cache: no cache directory (set PARTGRASP_CACHE_DIR or HOME)".into());
        return Err(not_found(&tried));
    };
    let cached = cached_path(&cache);
    if cached.is_file() {
        match Library::load(&cached) {
            Ok(l) => return Ok(l),
            Err(e) => tried.push(format!("the cache {}: {e}", cached.display())),
        }
    } else {
        tried.push(format!("the cache: no {}", cached.display()));
    }
    if std::env::var_os("PARTGRASP_COACD_NO_FETCH").is_some_and(|v| v == "1") {
        tried.push("PyPI: not fetched (PARTGRASP_COACD_NO_FETCH=1)".into());
        return Err(not_found(&tried));
    }
    match fetch(&cache).and_then(|p| Library::load(&p)) {
        Ok(l) => Ok(l),
        Err(e) => {
            tried.push(format!("PyPI's coacd=={VERSION} wheel: {e}"));
            Err(not_found(&tried))
        }
    }
}

fn not_found(tried: &[String]) -> String {
    format!(
        "CoACD {VERSION}'s library (lib_coacd.so) was not found; tried: {}. `mesh.decomposer = \"vhacd\"` \
         in the object file decomposes with parry's VHACD, which needs no library",
        tried.join("; ")
    )
}

/// Downloads the wheel into a temporary folder beside the cache entry, unpacks it, checks its version
/// and moves it into place; returns the library's path. Concurrent fetches each unpack their own copy
/// and the first rename wins.
fn fetch(cache: &Path) -> std::result::Result<PathBuf, String> {
    let run = |args: &[&std::ffi::OsStr]| -> std::result::Result<(), String> {
        let out = std::process::Command::new("python3")
            .args(args)
            .output()
            .map_err(|e| format!("cannot run python3: {e}"))?;
        if out.status.success() {
            return Ok(());
        }
        Err(String::from_utf8_lossy(&out.stderr).trim().to_string())
    };
    std::fs::create_dir_all(cache).map_err(|e| format!("{}: {e}", cache.display()))?;
    let tmp = cache.join(format!("coacd-{VERSION}.fetch{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    eprintln!(
        "partgrasp: fetching CoACD {VERSION} (PyPI's coacd wheel, 2.7 MB, once) into {}",
        cache.display()
    );
    let os = |s: &str| std::ffi::OsString::from(s);
    let wheels = tmp.join("wheel");
    run(&[
        &os("-m"),
        &os("pip"),
        &os("download"),
        &os("--quiet"),
        &os("--no-deps"),
        &os("--only-binary"),
        &os(":all:"),
        &os(&format!("coacd=={VERSION}")),
        &os("-d"),
        wheels.as_os_str(),
    ])?;
    let wheel = std::fs::read_dir(&wheels)
        .map_err(|e| e.to_string())?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .find(|p| p.extension().is_some_and(|x| x == "whl"))
        .ok_or("pip downloaded no wheel")?;
    let unpacked = tmp.join("unpacked");
    run(&[
        &os("-m"),
        &os("zipfile"),
        &os("-e"),
        wheel.as_os_str(),
        unpacked.as_os_str(),
    ])?;
    let metadata = unpacked
        .join(format!("coacd-{VERSION}.dist-info"))
        .join("METADATA");
    let text =
        std::fs::read_to_string(&metadata).map_err(|e| format!("{}: {e}", metadata.display()))?;
    if !text
        .lines()
        .any(|l| l.trim() == format!("Version: {VERSION}"))
    {
        return Err(format!("{} is not version {VERSION}", wheel.display()));
    }
    let dest = cache.join(format!("coacd-{VERSION}"));
    if std::fs::rename(&unpacked, &dest).is_err() && !cached_path(cache).is_file() {
        return Err(format!("cannot move the wheel into {}", dest.display()));
    }
    let _ = std::fs::remove_dir_all(&tmp);
    Ok(cached_path(cache))
}
