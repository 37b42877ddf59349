//! ARCHITECTURE.md's layer table against the code: each module's `imports` column is exactly
//! the other top-level modules its files name (`crate::<module>` in the library, `dac::<module>`
//! in the benchmarks), and every one of them sits on a lower layer: the table cannot drift, and
//! nothing imports upward.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

struct Row {
    layer: u32,
    /// Its files: `src/<module>.rs` and everything under `src/<module>/`.
    files: Vec<PathBuf>,
    /// How its files name the library's modules: `crate::` or `dac::`.
    prefix: &'static str,
    imports: BTreeSet<String>,
}

/// The names in backticks in `cell` (`—` for none).
fn names(cell: &str) -> BTreeSet<String> {
    cell.split('`')
        .skip(1)
        .step_by(2)
        .map(str::to_string)
        .collect()
}

fn rust_files(path: &Path) -> Vec<PathBuf> {
    if path.is_file() {
        return vec![path.to_path_buf()];
    }
    if !path.is_dir() {
        return Vec::new();
    }
    let mut files = Vec::new();
    for entry in std::fs::read_dir(path).unwrap() {
        files.extend(rust_files(&entry.unwrap().path()));
    }
    files.retain(|f| f.extension().is_some_and(|e| e == "rs"));
    files
}

/// The table's rows by module; the command line's row ("everything above") is not checked.
fn table() -> BTreeMap<String, Row> {
    let text = std::fs::read_to_string(Path::new(ROOT).join("ARCHITECTURE.md")).unwrap();
    let src = Path::new(ROOT).join("src");
    let mut rows = BTreeMap::new();
    for line in text.lines().filter(|l| l.starts_with("| ")) {
        let cells: Vec<&str> = line.split(" | ").collect();
        let Ok(layer) = cells[0].trim_start_matches("| ").parse::<u32>() else {
            continue; // the header and its rule
        };
        let module = names(cells[1])
            .into_iter()
            .next()
            .expect("a module in backticks");
        let (files, prefix) = match cells[1].strip_prefix("binary: ") {
            Some(_) if module == "main.rs" => continue,
            Some(_) => (rust_files(&src.join("bin/dac").join(&module)), "dac::"),
            None => {
                let mut files = rust_files(&src.join(&module));
                let single = src.join(format!("{module}.rs"));
                if single.exists() {
                    files.push(single);
                }
                (files, "crate::")
            }
        };
        assert!(
            !files.is_empty(),
            "ARCHITECTURE.md names `{module}`: no such module"
        );
        let imports = names(cells[3].trim_end_matches(" |"));
        let row = Row {
            layer,
            files,
            prefix,
            imports,
        };
        assert!(rows.insert(module.clone(), row).is_none(), "{module} twice");
    }
    rows
}

/// The modules of `modules` that `files` name after `prefix`, comments left out.
fn named(files: &[PathBuf], prefix: &str, modules: &BTreeSet<String>) -> BTreeSet<String> {
    let mut found = BTreeSet::new();
    for file in files {
        let text = std::fs::read_to_string(file).unwrap();
        for line in text.lines() {
            let code = line.split("//").next().unwrap();
            for (at, _) in code.match_indices(prefix) {
                let rest = &code[at + prefix.len()..];
                let name: String = rest
                    .chars()
                    .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                    .collect();
                if modules.contains(&name) {
                    found.insert(name);
                }
            }
        }
    }
    found
}

#[test]
fn architecture_md_lists_exactly_what_each_module_imports_and_all_of_it_is_below() {
    let rows = table();
    let src = Path::new(ROOT).join("src");
    let lib = std::fs::read_to_string(src.join("lib.rs")).unwrap();
    let modules: BTreeSet<String> = lib
        .lines()
        .filter_map(|l| l.strip_prefix("pub mod "))
        .map(|m| m.trim_end_matches(';').to_string())
        .collect();
    for module in &modules {
        assert!(
            rows.contains_key(module),
            "ARCHITECTURE.md has no row for `{module}`"
        );
    }
    for (module, row) in &rows {
        let mut imports = named(&row.files, row.prefix, &modules);
        imports.remove(module);
        assert_eq!(
            imports, row.imports,
            "`{module}`: what its files import (left) against ARCHITECTURE.md (right)"
        );
        for import in &imports {
            let below = &rows[import];
            assert!(
                below.layer < row.layer,
                "`{module}` (layer {}) imports `{import}` (layer {})",
                row.layer,
                below.layer
            );
        }
    }
}
