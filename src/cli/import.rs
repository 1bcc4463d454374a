//! `jetsde import-jetspin INPUT -o SCENE`: a JETSPIN input file converted into a scene file
//! (the conversion and its decisions are documented in [`crate::jet::import`]).

use std::path::Path;

use crate::error::{Error, Result};
use crate::jet::import::{self, ImportOptions};

/// Convert `input`, write the scene to `out`, and tell the user what was substituted or
/// dropped (the same notes are comments in the scene).
pub(super) fn import_jetspin(input: &Path, out: &Path, conventions: &str, name: Option<&str>, drop_unsupported: bool) -> Result<()> {
    let opts = ImportOptions { conventions: conventions.to_string(), name: name.map(str::to_string), drop_unsupported };
    let imp = import::import_file(input, &opts)?;
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    crate::output::write_atomic(out, imp.text.as_bytes())?;
    for n in &imp.notes {
        eprintln!("note: {n}");
    }
    println!(
        "wrote {} (scene {}, conventions {}) from {}; check it with `jetsde scene show {}`",
        out.display(),
        imp.scene.spec.name,
        imp.scene.spec.conventions,
        input.display(),
        out.display()
    );
    Ok(())
}
