//! Lists of path groups for batch commands (`union --pairs`, `retrieve --queries`): CSV, one group
//! per row (a first row of column names, words such as `a,b` or `parts`, is a header), or JSONL, one object
//! per line with `"parts": [PATH, ...]` or `"a"` and `"b"`. Blank lines and lines starting with `#`
//! are skipped; relative paths are relative to the list's folder.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};

/// How many paths a group must have.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Arity {
    Exactly(usize),
    AtLeast(usize),
}

impl Arity {
    fn accepts(self, n: usize) -> bool {
        match self {
            Arity::Exactly(m) => n == m,
            Arity::AtLeast(m) => n >= m,
        }
    }

    fn describe(self) -> String {
        match self {
            Arity::Exactly(m) => format!("expected {m} paths"),
            Arity::AtLeast(m) => format!(
                "expected at least {m} path{}",
                if m == 1 { "" } else { "s" }
            ),
        }
    }
}

/// Reads `list` (called `what` in errors) into groups of paths, in the list's order.
pub fn read_groups(list: &Path, what: &str, arity: Arity) -> Result<Vec<Vec<PathBuf>>> {
    let text = std::fs::read_to_string(list)
        .with_context(|| format!("{}: cannot read the {what}", list.display()))?;
    let base = list.parent().unwrap_or(Path::new("."));
    let resolve = |p: &str| {
        let p = Path::new(p.trim());
        if p.is_absolute() {
            p.to_owned()
        } else {
            base.join(p)
        }
    };
    let jsonl = list
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("jsonl"))
        || text.trim_start().starts_with('{');
    let first = first_row(&text);
    let mut groups = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let at = || format!("{}:{}", list.display(), n + 1);
        let fields = if jsonl {
            json_fields(line).with_context(at)?
        } else {
            csv_fields(line)
        };
        if !arity.accepts(fields.len()) || fields.iter().any(|f| f.is_empty()) {
            bail!("{}: {} fields, {}", at(), fields.len(), arity.describe());
        }
        let group: Vec<PathBuf> = fields.iter().map(|f| resolve(f)).collect();
        if !jsonl && groups.is_empty() && n == first && is_header(&fields) {
            continue;
        }
        groups.push(group);
    }
    if groups.is_empty() {
        bail!("{}: nothing in the {what}", list.display());
    }
    Ok(groups)
}

/// The paths of one JSONL line: its `parts` array, or its `a` and `b`.
fn json_fields(line: &str) -> Result<Vec<String>> {
    let v: serde_json::Value = serde_json::from_str(line).context("not JSON")?;
    if let Some(parts) = v.get("parts") {
        return parts
            .as_array()
            .context("\"parts\" must be an array of paths")?
            .iter()
            .map(|p| {
                p.as_str()
                    .map(str::to_owned)
                    .context("\"parts\" must be an array of paths")
            })
            .collect();
    }
    ["a", "b"]
        .iter()
        .map(|k| {
            v.get(*k)
                .and_then(|x| x.as_str())
                .map(str::to_owned)
                .with_context(|| format!("needs a string field \"{k}\" (or an array \"parts\")"))
        })
        .collect()
}

/// Whether a CSV row is a header: every field a column name (letters, digits, `_`, `-` and
/// spaces, starting with a letter), none a path (a path has a separator or an extension). A first
/// row of paths that do not resolve is data, and fails as such.
fn is_header(fields: &[String]) -> bool {
    fields.iter().all(|f| {
        f.starts_with(|c: char| c.is_alphabetic())
            && f.chars()
                .all(|c| c.is_alphanumeric() || matches!(c, '_' | '-' | ' '))
    })
}

fn first_row(text: &str) -> usize {
    text.lines()
        .position(|l| !l.trim().is_empty() && !l.trim().starts_with('#'))
        .unwrap_or(0)
}

/// Splits one CSV row (RFC 4180 quotes).
fn csv_fields(line: &str) -> Vec<String> {
    let mut fields = vec![String::new()];
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '"' if quoted && chars.peek() == Some(&'"') => {
                chars.next();
                fields.last_mut().unwrap().push('"');
            }
            '"' => quoted = !quoted,
            ',' if !quoted => fields.push(String::new()),
            c => fields.last_mut().unwrap().push(c),
        }
    }
    fields.into_iter().map(|f| f.trim().to_owned()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fresh folder for one test's lists.
    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("specunion-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn csv_rows_split_with_quotes() {
        assert_eq!(csv_fields("a.obj, b.obj"), ["a.obj", "b.obj"]);
        assert_eq!(
            csv_fields("\"x,1.obj\",\"y\"\"2.obj\""),
            ["x,1.obj", "y\"2.obj"]
        );
    }

    #[test]
    fn groups_of_any_size_from_csv_and_jsonl() {
        let dir = scratch("lists");
        let csv = dir.join("q.csv");
        std::fs::write(&csv, "parts\n# a comment\na.ply\nb.ply, c.ply, d.ply\n").unwrap();
        let groups = read_groups(&csv, "query list", Arity::AtLeast(1)).unwrap();
        assert_eq!(groups.len(), 2);
        assert_eq!(
            groups[1],
            [dir.join("b.ply"), dir.join("c.ply"), dir.join("d.ply")]
        );
        let err = read_groups(&csv, "pairs list", Arity::Exactly(2)).unwrap_err();
        assert!(
            format!("{err:#}").contains("q.csv:1: 1 fields, expected 2 paths"),
            "{err:#}"
        );
        let jsonl = dir.join("q.jsonl");
        std::fs::write(
            &jsonl,
            "{\"parts\": [\"/x/a.ply\", \"b.ply\"]}\n{\"a\": \"c.ply\", \"b\": \"d.ply\"}\n",
        )
        .unwrap();
        let groups = read_groups(&jsonl, "query list", Arity::AtLeast(1)).unwrap();
        assert_eq!(groups[0], [PathBuf::from("/x/a.ply"), dir.join("b.ply")]);
        assert_eq!(groups[1], [dir.join("c.ply"), dir.join("d.ply")]);
        std::fs::write(&jsonl, "{\"parts\": 3}\n").unwrap();
        let err = read_groups(&jsonl, "query list", Arity::AtLeast(1)).unwrap_err();
        assert!(format!("{err:#}").contains("q.jsonl:1"), "{err:#}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_header_is_told_by_its_words_not_by_missing_files() {
        let dir = scratch("header");
        let csv = dir.join("pairs.csv");
        // None of these files exists: every row is data, the first included.
        std::fs::write(&csv, "missing/a.ply,missing/b.ply\nc.ply,d.ply\n").unwrap();
        let groups = read_groups(&csv, "pairs list", Arity::Exactly(2)).unwrap();
        assert_eq!(groups.len(), 2);
        assert_eq!(
            groups[0],
            [dir.join("missing/a.ply"), dir.join("missing/b.ply")]
        );
        for header in ["a,b", "part_a, part b", "A,B"] {
            std::fs::write(&csv, format!("{header}\nc.ply,d.ply\n")).unwrap();
            let groups = read_groups(&csv, "pairs list", Arity::Exactly(2)).unwrap();
            assert_eq!(groups, [[dir.join("c.ply"), dir.join("d.ply")]], "{header}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
