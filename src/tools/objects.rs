//! `partgrasp objects …`: the object library as a table, and the category generators written out (or
//! checked against the files in `scenes/objects`).

use std::path::{Path, PathBuf};

use crate::base::error::{Error, Result};
use crate::model::scene::library::{self, Variant};
use crate::model::scene::ObjectSpec;

/// The object TOML files in a folder, sorted.
pub fn object_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let entries = std::fs::read_dir(dir).map_err(|source| Error::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut paths: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    paths.sort();
    Ok(paths)
}

/// Every object file in `dir`, loaded.
pub fn load_all(dir: &Path) -> Result<Vec<ObjectSpec>> {
    object_files(dir)?
        .iter()
        .map(|p| ObjectSpec::load(p))
        .collect()
}

/// A Markdown table of the objects in `dir`: category, parts, mass and size.
pub fn table(dir: &Path) -> Result<String> {
    let mut out = String::from(
        "| object | category | parts | mass (g) | size x × y × z (mm) |\n|---|---|---|---:|---|\n",
    );
    for o in load_all(dir)? {
        let (lo, hi) = o.aabb(&o.rest_rotation);
        let d = (hi - lo) * 1e3;
        let parts: Vec<&str> = o.parts.iter().map(|p| p.name.as_str()).collect();
        out += &format!(
            "| {} | {} | {} | {:.0} | {:.0} × {:.0} × {:.0} |\n",
            o.name,
            o.category,
            parts.join(", "),
            o.mass() * 1e3,
            d.x,
            d.y,
            d.z
        );
    }
    Ok(out)
}

/// What [`generate`] did.
#[derive(Debug, Default)]
pub struct Generated {
    /// Files written.
    pub written: Vec<PathBuf>,
    /// With `check`: files that differ from what the generator makes.
    pub stale: Vec<PathBuf>,
}

/// Writes `names` (all categories when empty) from their generators into `out`; with `check`, writes
/// nothing and lists the files that differ.
pub fn generate(names: &[String], variant: Variant, out: &Path, check: bool) -> Result<Generated> {
    let names: Vec<String> = if names.is_empty() {
        library::catalog().map(|(n, ..)| n.to_string()).collect()
    } else {
        names.to_vec()
    };
    let mut done = Generated::default();
    for name in &names {
        let g = library::generate(name, variant).ok_or_else(|| {
            let known: Vec<&str> = library::catalog().map(|(n, ..)| n).collect();
            Error::invalid(
                out,
                "names",
                format!("no generator `{name}`; known: {}", known.join(", ")),
            )
        })?;
        let text = library::to_toml(name, variant, &g);
        let path = out.join(format!("{name}.toml"));
        if check {
            if std::fs::read_to_string(&path).ok().as_deref() != Some(text.as_str()) {
                done.stale.push(path);
            }
            continue;
        }
        // Built before writing: a generator bug fails here, not at the next run.
        ObjectSpec::from_file(&g.file, &path)?;
        let write_err = |source| Error::Write {
            path: path.clone(),
            source,
        };
        std::fs::create_dir_all(out).map_err(write_err)?;
        std::fs::write(&path, text).map_err(write_err)?;
        done.written.push(path);
    }
    Ok(done)
}
