//! The records kept under `results/<track>/` regenerate the committed tables byte for
//! byte: `cgp compare --results results/<track>` writes the same `comparison.md` and
//! `comparison.csv` as `results/<track>/table/`, and the README quotes that Markdown
//! table verbatim. Every number the README reports is thus recomputed from the episodes
//! on any clone.

use std::path::{Path, PathBuf};

mod common;

use common::{arg, cgp};

/// The tracks: folders of `results/` with a committed `table/`.
fn tracks() -> Vec<PathBuf> {
    let root = Path::new("results");
    let mut out: Vec<PathBuf> = std::fs::read_dir(root)
        .expect("results/ is committed")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.join("table").is_dir())
        .collect();
    out.sort();
    out
}

/// The first Markdown table of `text`: its consecutive lines starting with `|`.
fn first_table(text: &str) -> String {
    text.lines()
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'))
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn the_kept_records_regenerate_the_committed_tables_byte_for_byte() {
    let tracks = tracks();
    assert!(!tracks.is_empty(), "no results/<track>/table/ committed");
    let readme = std::fs::read_to_string("README.md").expect("README");
    for track in tracks {
        let out = common::scratch("results", &track.display().to_string().replace('/', "-"));
        let (ok, text) = cgp(&[
            "compare",
            "--results",
            arg(&track),
            "--out",
            arg(&out),
            "--inference-repeats",
            "0",
        ]);
        assert!(ok, "{}: {text}", track.display());
        for file in ["comparison.md", "comparison.csv"] {
            let want = std::fs::read(track.join("table").join(file)).expect("committed");
            let got = std::fs::read(out.join(file)).expect("written");
            assert!(
                want == got,
                "{}: {file} regenerated differs from the committed one:\n{}",
                track.display(),
                String::from_utf8_lossy(&got)
            );
        }
        let md = std::fs::read_to_string(out.join("comparison.md")).expect("md");
        let table = first_table(&md);
        assert!(
            !table.is_empty(),
            "{}: no table in comparison.md",
            track.display()
        );
        assert!(
            readme.contains(&table),
            "{}: the README does not quote the regenerated table:\n{table}",
            track.display()
        );
    }
}
