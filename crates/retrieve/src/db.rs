//! [`ShapeIndex`]: complete shapes' spectra in one SQLite file.
//!
//! # Schema (version [`SCHEMA_VERSION`], in `PRAGMA user_version`)
//!
//! - `shapes`: one row per (content, recipe): `id` (never reused), `path` (canonical, absolute),
//!   `label` (optional: an identity or class), `content_hash` (SHA-256 of the file's bytes, hex, then
//!   the scan repairs asked, if any, as `+weld-tolerance=T+min-component=F+fill-holes=R+simplify=N`),
//!   the recipe (`k`, `bc`, `mass`, `laplacian`) and `weld` (mesh cleaning), `vertices`, `faces`,
//!   `area` (file units²), `boundary_vertices`, `components`, `count` eigenvalues (≤ k: a coarse
//!   mesh has fewer) as `spectrum`, a little-endian f64 blob of 8·count bytes (a CHECK
//!   constraint), and `added` (UTC). UNIQUE (content_hash, k, bc, mass, laplacian, weld).
//! - `meta`: `generation`, incremented by every transaction that changes `shapes`.
//! - `packed`: cached signature matrices ([`crate::search::Packed`]) per (bc, mass, laplacian,
//!   width, signature), tagged with the generation they were built from; a stale one is rebuilt.
//!
//! `PRAGMA application_id` is [`APPLICATION_ID`], so another program's SQLite file is told apart
//! from an index.
//!
//! # Promises
//!
//! - WAL journal: readers never block the writer nor see its uncommitted rows; a reader's
//!   statement or transaction sees one committed state throughout.
//! - Every add is one transaction with `synchronous = FULL`: a crash, a kill or a power cut
//!   leaves every committed row intact and no partial one (SQLite's atomic commit).
//! - Adding a content hash + recipe that is already there changes nothing ([`Added::Exists`]);
//!   the same path + recipe with other content (an edited file) replaces the old row.
//! - A newer schema, a foreign SQLite file, a non-SQLite file and a damaged one are refused with
//!   [`IndexError`]s that say so.

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::time::Duration;

use rusqlite::{params, Connection, OpenFlags, OptionalExtension, Row, TransactionBehavior};
use serde::Serialize;
use spectrum::{BoundaryCondition, LaplacianKind, MassKind, Recipe};

use crate::error::{sql, IndexError, BUSY_SECONDS};
use crate::search::{f64_bytes, f64_values, Hit, Nearest, Packed, QuerySignature};
use crate::signature::Signature;

/// The schema this code reads and writes.
pub const SCHEMA_VERSION: i64 = 1;
/// `PRAGMA application_id` of an index: "SPUN".
pub const APPLICATION_ID: i32 = 0x5350_554e;
/// The most eigenvalues a row may hold.
pub const MAX_EIGENVALUES: usize = 200;
/// Eigenvalues computed per indexed shape by default: more than the union model's 20, so that
/// a later signature can use them.
pub const DEFAULT_K: usize = 50;
/// Eigenvalues compared by default: the union model's k.
pub const DEFAULT_WIDTH: usize = 20;

const SCHEMA: &str = "
CREATE TABLE meta (key TEXT PRIMARY KEY, value INTEGER NOT NULL);
INSERT INTO meta (key, value) VALUES ('generation', 0);
CREATE TABLE shapes (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    path TEXT NOT NULL,
    label TEXT,
    content_hash TEXT NOT NULL,
    k INTEGER NOT NULL CHECK (k BETWEEN 1 AND 200),
    bc TEXT NOT NULL,
    mass TEXT NOT NULL,
    laplacian TEXT NOT NULL,
    weld INTEGER NOT NULL,
    vertices INTEGER NOT NULL,
    faces INTEGER NOT NULL,
    area REAL NOT NULL,
    boundary_vertices INTEGER NOT NULL,
    components INTEGER NOT NULL,
    count INTEGER NOT NULL CHECK (count BETWEEN 1 AND k),
    spectrum BLOB NOT NULL CHECK (length(spectrum) = 8 * count),
    added TEXT NOT NULL DEFAULT (strftime('%Y-%m-%dT%H:%M:%SZ', 'now')),
    UNIQUE (content_hash, k, bc, mass, laplacian, weld)
);
CREATE INDEX shapes_by_path ON shapes (path);
CREATE TABLE packed (
    bc TEXT NOT NULL,
    mass TEXT NOT NULL,
    laplacian TEXT NOT NULL,
    width INTEGER NOT NULL,
    signature TEXT NOT NULL,
    generation INTEGER NOT NULL,
    ids BLOB NOT NULL,
    matrix BLOB NOT NULL,
    PRIMARY KEY (bc, mass, laplacian, width, signature)
);
";

const COLUMNS: &str = "id, path, label, content_hash, k, bc, mass, laplacian, weld, vertices, \
                       faces, area, boundary_vertices, components, spectrum, added";

/// The hex SHA-256 of a file's bytes: the identity of its content.
pub fn content_hash(bytes: &[u8]) -> String {
    use sha2::{Digest, Sha256};
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// The `content_hash` a row stores for a file's `bytes` cleaned by `clean`: its [`content_hash`],
/// followed by the scan repairs asked (nothing when none), so that a file added again with other
/// repairs replaces its row (as an edited file does) and with the same ones is a no-op:
/// `+weld-tolerance=T`, `+min-component=F`, `+fill-holes=R`, `+simplify=N`.
pub fn content_identity(bytes: &[u8], clean: &spectrum::CleanOptions) -> String {
    let mut identity = content_hash(bytes);
    if clean.weld_tolerance > 0.0 {
        identity += &format!("+weld-tolerance={}", clean.weld_tolerance);
    }
    if clean.min_component_fraction > 0.0 {
        identity += &format!("+min-component={}", clean.min_component_fraction);
    }
    if clean.fill_holes_below > 0.0 {
        identity += &format!("+fill-holes={}", clean.fill_holes_below);
    }
    if clean.simplify_to > 0 {
        identity += &format!("+simplify={}", clean.simplify_to);
    }
    identity
}

/// What a row holds besides its id: where the shape is, what it is, and its spectrum. Given to
/// [`ShapeIndex::add`]; read back inside a [`Shape`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ShapeData {
    pub path: String,
    pub label: Option<String>,
    pub content_hash: String,
    #[serde(flatten)]
    pub recipe: Recipe,
    /// Whether vertices with equal coordinates were welded when the mesh was read.
    pub weld: bool,
    pub vertices: usize,
    pub faces: usize,
    /// File units².
    pub area: f64,
    pub boundary_vertices: usize,
    pub components: usize,
    /// Ascending, at most `recipe.k` (fewer when the mesh has fewer unknowns).
    pub eigenvalues: Vec<f64>,
}

impl ShapeData {
    /// The row of a computed spectrum of the file at `path` (canonical), whose content (and
    /// repairs) `content_hash` identifies ([`content_identity`]), read with `weld`.
    pub fn of_spectrum(
        s: spectrum::Spectrum,
        path: String,
        label: Option<String>,
        content_hash: String,
        weld: bool,
    ) -> Self {
        Self {
            path,
            label,
            content_hash,
            recipe: s.recipe,
            weld,
            vertices: s.vertices,
            faces: s.faces,
            area: s.area,
            boundary_vertices: s.boundary_vertices,
            components: s.components,
            eigenvalues: s.eigenvalues,
        }
    }
}

/// One row of the index.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Shape {
    pub id: i64,
    #[serde(flatten)]
    pub data: ShapeData,
    /// When it was added (UTC, ISO 8601).
    pub added: String,
}

/// What [`ShapeIndex::add`] did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Added {
    New {
        id: i64,
    },
    /// The same content with the same recipe was already there (under `path`): nothing changed.
    Exists {
        id: i64,
        path: String,
    },
    /// The same path and recipe held other content (the file was edited): row `previous` was
    /// replaced by row `id`.
    Replaced {
        id: i64,
        previous: i64,
    },
}

/// What to remove.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target<'a> {
    Id(i64),
    /// A stored path, or every stored path below this directory.
    Path(&'a str),
}

/// Rows are comparable when these agree (k may differ: the first `width` eigenvalues are used).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
pub struct Group {
    pub bc: BoundaryCondition,
    pub mass: MassKind,
    pub laplacian: LaplacianKind,
}

impl Group {
    pub fn of(recipe: &Recipe) -> Self {
        Group {
            bc: recipe.bc,
            mass: recipe.mass,
            laplacian: recipe.laplacian,
        }
    }

    fn describe(&self) -> String {
        format!(
            "{}/{}/{}",
            self.bc.name(),
            self.mass.name(),
            self.laplacian.name()
        )
    }
}

/// One cached signature matrix: which rows, which signature, how many eigenvalues.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct PackKey {
    pub group: Group,
    pub width: usize,
    pub signature: Signature,
}

impl PackKey {
    /// The matrices a query of shapes added with `recipe` uses by default: the first
    /// min(k, [`DEFAULT_WIDTH`]) eigenvalues, every signature (relative is the CLI's default).
    pub fn defaults(recipe: &Recipe) -> Vec<PackKey> {
        Signature::ALL
            .into_iter()
            .map(|signature| PackKey {
                group: Group::of(recipe),
                width: recipe.k.min(DEFAULT_WIDTH),
                signature,
            })
            .collect()
    }
}

/// A query: the eigenvalues to compare (all of them are used: n = their count), the recipe
/// that made them, the shape's area when known, and the signature.
#[derive(Debug, Clone, PartialEq)]
pub struct Query<'a> {
    pub eigenvalues: &'a [f64],
    pub recipe: Recipe,
    pub area: Option<f64>,
    pub signature: Signature,
    /// One weight per eigenvalue for the log and relative signatures, e.g. 1 / log-sd of a
    /// predicted spectrum's interval ([`crate::Signature::weighted_distance`]); None: all 1.
    pub weights: Option<&'a [f64]>,
}

/// A ranked answer.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Match {
    pub rank: usize,
    pub distance: f64,
    /// 1 − d / d_next, d_next the distance of the first match below this one with another label
    /// (any match below, where this one has no label): 0 for a tie with the next other answer, 1
    /// for an exact match. None when no such match is among those returned. A caller who
    /// answers only above a margin trades answers for accuracy.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub margin: Option<f64>,
    #[serde(flatten)]
    pub shape: Shape,
}

/// Fills each match's [`Match::margin`] (`matches` nearest first).
pub fn set_margins(matches: &mut [Match]) {
    for i in 0..matches.len() {
        let label = matches[i].shape.data.label.clone();
        let next = matches[i + 1..]
            .iter()
            .find(|m| m.shape.data.label != label || label.is_none());
        matches[i].margin = next.map(|m| match m.distance > 0.0 {
            true => 1.0 - matches[i].distance / m.distance,
            false => 0.0,
        });
    }
}

/// The answer to a [`Query`].
#[derive(Debug, Clone, PartialEq)]
pub struct SearchResult {
    pub signature: Signature,
    /// Eigenvalues compared.
    pub width: usize,
    /// Comparable rows scanned (one per content).
    pub searched: usize,
    /// Whether the signature matrix had to be rebuilt from the rows (stale or absent).
    pub rebuilt: bool,
    pub matches: Vec<Match>,
}

/// Shapes per recipe, for [`Info`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecipeCount {
    #[serde(flatten)]
    pub recipe: Recipe,
    pub weld: bool,
    pub shapes: usize,
    /// Rows with fewer than k eigenvalues (coarse meshes).
    pub truncated: usize,
}

/// A cached signature matrix, for [`Info`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PackInfo {
    #[serde(flatten)]
    pub group: Group,
    pub width: usize,
    pub signature: Signature,
    pub rows: usize,
    /// Built from the current generation (else the next query rebuilds it).
    pub current: bool,
}

/// What [`ShapeIndex::info`] reports.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Info {
    pub path: String,
    pub schema_version: i64,
    pub journal_mode: String,
    /// The main file's size (the WAL aside).
    pub file_bytes: u64,
    pub generation: i64,
    pub shapes: usize,
    pub distinct_contents: usize,
    pub labels: usize,
    pub recipes: Vec<RecipeCount>,
    pub packed: Vec<PackInfo>,
    /// `PRAGMA quick_check`'s answer ("ok" when sound), when asked for.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub integrity: Option<String>,
}

/// An open index file. See the module docs for the schema and the promises.
pub struct ShapeIndex {
    conn: Connection,
    path: PathBuf,
}

struct Header {
    application_id: i32,
    user_version: i64,
    objects: i64,
}

impl ShapeIndex {
    /// Opens the index at `path`, creating an empty one if there is no file (or an empty file).
    pub fn create(path: &Path) -> Result<Self, IndexError> {
        Self::connect(path, true)
    }

    /// Opens an existing index.
    pub fn open(path: &Path) -> Result<Self, IndexError> {
        Self::connect(path, false)
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn connect(path: &Path, create: bool) -> Result<Self, IndexError> {
        if !create && !path.exists() {
            return Err(IndexError::Missing {
                path: path.to_owned(),
            });
        }
        let e = sql(path, "opening the index");
        let mut flags = OpenFlags::SQLITE_OPEN_READ_WRITE | OpenFlags::SQLITE_OPEN_NO_MUTEX;
        if create {
            flags |= OpenFlags::SQLITE_OPEN_CREATE;
        }
        let conn = Connection::open_with_flags(path, flags).map_err(&e)?;
        conn.busy_timeout(Duration::from_secs(BUSY_SECONDS))
            .map_err(&e)?;
        let mut index = ShapeIndex {
            conn,
            path: path.to_owned(),
        };
        let header = index.header().map_err(&e)?;
        if header.objects == 0 && header.application_id == 0 && header.user_version == 0 {
            if !create {
                return Err(index.foreign("an empty database"));
            }
            index.initialize().map_err(&e)?;
        }
        index.check(index.header().map_err(&e)?)?;
        let mode: String = index
            .conn
            .pragma_query_value(None, "journal_mode", |r| r.get(0))
            .map_err(&e)?;
        if !mode.eq_ignore_ascii_case("wal") {
            index
                .conn
                .pragma_update_and_check(None, "journal_mode", "WAL", |r| r.get::<_, String>(0))
                .map_err(&e)?;
        }
        index
            .conn
            .pragma_update(None, "synchronous", "FULL")
            .map_err(&e)?;
        // Reads straight from the page cache: the packed matrices are large blobs.
        index
            .conn
            .pragma_update(None, "mmap_size", 1i64 << 30)
            .map_err(&e)?;
        Ok(index)
    }

    fn header(&self) -> rusqlite::Result<Header> {
        Ok(Header {
            application_id: self
                .conn
                .pragma_query_value(None, "application_id", |r| r.get(0))?,
            user_version: self
                .conn
                .pragma_query_value(None, "user_version", |r| r.get(0))?,
            objects: self
                .conn
                .query_row("SELECT count(*) FROM sqlite_schema", [], |r| r.get(0))?,
        })
    }

    fn initialize(&mut self) -> rusqlite::Result<()> {
        self.conn
            .pragma_update_and_check(None, "journal_mode", "WAL", |r| r.get::<_, String>(0))?;
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        // Another process may have created it meanwhile.
        let objects: i64 = tx.query_row("SELECT count(*) FROM sqlite_schema", [], |r| r.get(0))?;
        if objects == 0 {
            tx.execute_batch(SCHEMA)?;
            tx.pragma_update(None, "application_id", APPLICATION_ID)?;
            tx.pragma_update(None, "user_version", SCHEMA_VERSION)?;
        }
        tx.commit()
    }

    fn foreign(&self, reason: impl Into<String>) -> IndexError {
        IndexError::Foreign {
            path: self.path.clone(),
            reason: reason.into(),
        }
    }

    fn check(&self, h: Header) -> Result<(), IndexError> {
        if h.application_id != APPLICATION_ID {
            return Err(self.foreign(format!(
                "an SQLite database of another kind: application_id {:#010x}, {} schema objects",
                h.application_id, h.objects
            )));
        }
        if h.user_version > SCHEMA_VERSION {
            return Err(IndexError::NewerSchema {
                path: self.path.clone(),
                found: h.user_version,
                known: SCHEMA_VERSION,
            });
        }
        if h.user_version < 1 {
            return Err(self.foreign(format!("schema version {}", h.user_version)));
        }
        let tables: i64 = self
            .conn
            .query_row(
                "SELECT count(*) FROM sqlite_schema WHERE type = 'table' \
                 AND name IN ('meta', 'shapes', 'packed')",
                [],
                |r| r.get(0),
            )
            .map_err(sql(&self.path, "reading the schema"))?;
        if tables != 3 {
            return Err(IndexError::Corrupt {
                path: self.path.clone(),
                detail: format!("{} of its 3 tables are missing", 3 - tables),
            });
        }
        Ok(())
    }

    /// Adds one shape in its own transaction.
    pub fn add(&mut self, shape: &ShapeData) -> Result<Added, IndexError> {
        Ok(self.add_all(std::slice::from_ref(shape))?.remove(0))
    }

    /// Adds shapes in one transaction: all of them or, on an error, none.
    pub fn add_all(&mut self, shapes: &[ShapeData]) -> Result<Vec<Added>, IndexError> {
        for s in shapes {
            validate(s)?;
        }
        let e = sql(&self.path, "adding a shape");
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Immediate)
            .map_err(&e)?;
        let mut added = Vec::with_capacity(shapes.len());
        for s in shapes {
            added.push(insert(&tx, s).map_err(&e)?);
        }
        if added.iter().any(|a| !matches!(a, Added::Exists { .. })) {
            bump_generation(&tx).map_err(&e)?;
        }
        tx.commit().map_err(&e)?;
        Ok(added)
    }

    /// The row holding this content with this recipe: its id and path.
    pub fn find(
        &self,
        content_hash: &str,
        recipe: &Recipe,
        weld: bool,
    ) -> Result<Option<(i64, String)>, IndexError> {
        find(&self.conn, content_hash, recipe, weld).map_err(sql(&self.path, "reading the index"))
    }

    /// Every content hash stored with this recipe.
    pub fn hashes(&self, recipe: &Recipe, weld: bool) -> Result<HashSet<String>, IndexError> {
        let e = sql(&self.path, "reading the index");
        let mut stmt = self
            .conn
            .prepare(
                "SELECT content_hash FROM shapes WHERE k = ?1 AND bc = ?2 AND mass = ?3 \
                 AND laplacian = ?4 AND weld = ?5",
            )
            .map_err(&e)?;
        let rows = stmt
            .query_map(
                params![
                    recipe.k as i64,
                    recipe.bc.name(),
                    recipe.mass.name(),
                    recipe.laplacian.name(),
                    weld
                ],
                |r| r.get(0),
            )
            .map_err(&e)?;
        rows.collect::<rusqlite::Result<_>>().map_err(&e)
    }

    /// Every row, by id (one statement: one consistent state).
    pub fn list(&self) -> Result<Vec<Shape>, IndexError> {
        let e = sql(&self.path, "reading the index");
        let mut stmt = self
            .conn
            .prepare(&format!("SELECT {COLUMNS} FROM shapes ORDER BY id"))
            .map_err(&e)?;
        let mut rows = stmt.query([]).map_err(&e)?;
        let mut out = Vec::new();
        while let Some(row) = rows.next().map_err(&e)? {
            out.push(shape(row, &self.path)?);
        }
        Ok(out)
    }

    /// One row by id.
    pub fn get(&self, id: i64) -> Result<Option<Shape>, IndexError> {
        get(&self.conn, id, &self.path)
    }

    /// The number of rows.
    pub fn len(&self) -> Result<usize, IndexError> {
        self.conn
            .query_row("SELECT count(*) FROM shapes", [], |r| r.get::<_, i64>(0))
            .map(|n| n as usize)
            .map_err(sql(&self.path, "reading the index"))
    }

    pub fn is_empty(&self) -> Result<bool, IndexError> {
        Ok(self.len()? == 0)
    }

    /// Removes a row by id, or by path (the path itself, or every path under it as a
    /// directory), in one transaction. Returns what was removed: (id, path).
    pub fn remove(&mut self, target: Target) -> Result<Vec<(i64, String)>, IndexError> {
        let e = sql(&self.path, "removing shapes");
        let tx = self
            .conn
            .transaction_with_behavior(TransactionBehavior::Immediate)
            .map_err(&e)?;
        let removed: Vec<(i64, String)> = {
            let pair =
                |r: &Row<'_>| -> rusqlite::Result<(i64, String)> { Ok((r.get(0)?, r.get(1)?)) };
            match target {
                Target::Id(id) => tx
                    .query_row("SELECT id, path FROM shapes WHERE id = ?1", [id], pair)
                    .optional()
                    .map_err(&e)?
                    .into_iter()
                    .collect(),
                Target::Path(path) => {
                    let dir = format!("{}/", path.trim_end_matches('/'));
                    let mut stmt = tx
                        .prepare(
                            "SELECT id, path FROM shapes WHERE path = ?1 \
                             OR substr(path, 1, length(?2)) = ?2 ORDER BY id",
                        )
                        .map_err(&e)?;
                    let rows = stmt.query_map(params![path, dir], pair).map_err(&e)?;
                    rows.collect::<rusqlite::Result<_>>().map_err(&e)?
                }
            }
        };
        for (id, _) in &removed {
            tx.execute("DELETE FROM shapes WHERE id = ?1", [id])
                .map_err(&e)?;
        }
        if !removed.is_empty() {
            bump_generation(&tx).map_err(&e)?;
        }
        tx.commit().map_err(&e)?;
        Ok(removed)
    }

    /// Counts, recipes, cached matrices and, with `check`, SQLite's `quick_check` (reads every
    /// page: O(file size)).
    pub fn info(&self, check: bool) -> Result<Info, IndexError> {
        let e = sql(&self.path, "reading the index");
        let c = &self.conn;
        let count = |q: &str| {
            c.query_row(q, [], |r| r.get::<_, i64>(0))
                .map(|n| n as usize)
        };
        let generation = generation(c).map_err(&e)?;
        let mut recipes = Vec::new();
        {
            let mut stmt = c
                .prepare(
                    "SELECT k, bc, mass, laplacian, weld, count(*), sum(count < k) FROM shapes \
                     GROUP BY k, bc, mass, laplacian, weld ORDER BY k, bc, mass, laplacian, weld",
                )
                .map_err(&e)?;
            let mut rows = stmt.query([]).map_err(&e)?;
            while let Some(r) = rows.next().map_err(&e)? {
                let names: (i64, String, String, String) = (
                    r.get(0).map_err(&e)?,
                    r.get(1).map_err(&e)?,
                    r.get(2).map_err(&e)?,
                    r.get(3).map_err(&e)?,
                );
                let recipe =
                    parse_recipe(names.0, &names.1, &names.2, &names.3).ok_or_else(|| {
                        IndexError::Corrupt {
                            path: self.path.clone(),
                            detail: format!("an unknown recipe {names:?}"),
                        }
                    })?;
                recipes.push(RecipeCount {
                    recipe,
                    weld: r.get(4).map_err(&e)?,
                    shapes: r.get::<_, i64>(5).map_err(&e)? as usize,
                    truncated: r.get::<_, i64>(6).map_err(&e)? as usize,
                });
            }
        }
        let mut packed = Vec::new();
        {
            let mut stmt = c
                .prepare(
                    "SELECT bc, mass, laplacian, width, signature, generation, length(ids) / 8 \
                     FROM packed ORDER BY bc, mass, laplacian, width, signature",
                )
                .map_err(&e)?;
            let mut rows = stmt.query([]).map_err(&e)?;
            while let Some(r) = rows.next().map_err(&e)? {
                let (bc, mass, laplacian): (String, String, String) = (
                    r.get(0).map_err(&e)?,
                    r.get(1).map_err(&e)?,
                    r.get(2).map_err(&e)?,
                );
                let signature: String = r.get(4).map_err(&e)?;
                let (Some(recipe), Some(signature)) = (
                    parse_recipe(1, &bc, &mass, &laplacian),
                    Signature::from_name(&signature),
                ) else {
                    continue; // a cache entry this version does not know: ignored, harmless
                };
                packed.push(PackInfo {
                    group: Group::of(&recipe),
                    width: r.get::<_, i64>(3).map_err(&e)? as usize,
                    signature,
                    rows: r.get::<_, i64>(6).map_err(&e)? as usize,
                    current: r.get::<_, i64>(5).map_err(&e)? == generation,
                });
            }
        }
        let integrity = if check {
            let mut stmt = c.prepare("PRAGMA quick_check").map_err(&e)?;
            let lines = stmt
                .query_map([], |r| r.get::<_, String>(0))
                .map_err(&e)?
                .collect::<rusqlite::Result<Vec<_>>>()
                .map_err(&e)?;
            Some(lines.join("; "))
        } else {
            None
        };
        Ok(Info {
            path: self.path.display().to_string(),
            schema_version: SCHEMA_VERSION,
            journal_mode: c
                .pragma_query_value(None, "journal_mode", |r| r.get(0))
                .map_err(&e)?,
            file_bytes: std::fs::metadata(&self.path).map(|m| m.len()).unwrap_or(0),
            generation,
            shapes: count("SELECT count(*) FROM shapes").map_err(&e)?,
            distinct_contents: count("SELECT count(DISTINCT content_hash) FROM shapes")
                .map_err(&e)?,
            labels: count("SELECT count(DISTINCT label) FROM shapes").map_err(&e)?,
            recipes,
            packed,
            integrity,
        })
    }

    /// The `top` rows nearest to `query` under its signature, among rows of the same boundary
    /// condition, mass and Laplacian with at least as many eigenvalues (one per content).
    ///
    /// Everything is read in one read transaction (one consistent state, whatever a writer does
    /// meanwhile). The signature matrix is scanned from the `packed` cache when it is current; else
    /// it is rebuilt from the rows (O(rows)) and stored for the next query if no writer holds the
    /// lock at that moment.
    pub fn search(&mut self, query: &Query, top: usize) -> Result<SearchResult, IndexError> {
        let width = query.eigenvalues.len();
        let mut q = QuerySignature::new(query.signature, query.eigenvalues, query.area)?;
        q.weights = query.weights.map(|w| w.to_vec());
        let key = PackKey {
            group: Group::of(&query.recipe),
            width,
            signature: query.signature,
        };
        let path = self.path.clone();
        let e = sql(&path, "searching the index");
        let tx = self.conn.transaction().map_err(&e)?;
        let generation = generation(&tx).map_err(&e)?;
        let (hits, searched, built) = match stored_pack(&tx, &key, generation).map_err(&e)? {
            Some((rowid, rows)) => (
                scan_stored(&tx, rowid, rows, &q, top).map_err(&e)?,
                rows,
                None,
            ),
            None => {
                let packed = build_packs(&tx, key.group, width, &[key.signature], &path)?.remove(0);
                (packed.nearest(&q, top), packed.len(), Some(packed))
            }
        };
        if searched == 0 {
            return Err(IndexError::NothingComparable {
                path: path.clone(),
                wanted: format!("{} with at least {width} eigenvalues", key.group.describe()),
                held: held(&tx).map_err(&e)?,
            });
        }
        let mut matches = Vec::new();
        for (rank, hit) in hits.into_iter().enumerate() {
            let shape = get(&tx, hit.id, &path)?.ok_or_else(|| IndexError::BadRow {
                path: path.clone(),
                id: hit.id,
                reason: "in the signature matrix but not in the table".into(),
            })?;
            matches.push(Match {
                rank: rank + 1,
                distance: hit.distance,
                margin: None,
                shape,
            });
        }
        set_margins(&mut matches);
        tx.finish().map_err(&e)?;
        let rebuilt = built.is_some();
        if let Some(packed) = built {
            // Best effort: a busy or read-only file only means the next query rebuilds too.
            let _ = self.store_packs(key.group, &[&packed], generation, false);
        }
        Ok(SearchResult {
            signature: query.signature,
            width,
            searched,
            rebuilt,
            matches,
        })
    }

    /// Rebuilds every stale cached matrix and those in `wanted` that are missing. A writer calls
    /// it after a batch, so that the next query reads a current matrix. Returns how many
    /// matrices were written.
    pub fn refresh_packs(&mut self, wanted: &[PackKey]) -> Result<usize, IndexError> {
        let path = self.path.clone();
        let e = sql(&path, "caching signatures");
        let tx = self.conn.transaction().map_err(&e)?;
        let generation = generation(&tx).map_err(&e)?;
        let mut stale: HashMap<(Group, usize), Vec<Signature>> = HashMap::new();
        let mut existing = HashSet::new();
        {
            let mut stmt = tx
                .prepare("SELECT bc, mass, laplacian, width, signature, generation FROM packed")
                .map_err(&e)?;
            let mut rows = stmt.query([]).map_err(&e)?;
            while let Some(r) = rows.next().map_err(&e)? {
                let g = |i: usize| r.get::<_, String>(i);
                let (bc, mass, lap, sig) = (
                    g(0).map_err(&e)?,
                    g(1).map_err(&e)?,
                    g(2).map_err(&e)?,
                    g(4).map_err(&e)?,
                );
                let (Some(recipe), Some(signature)) = (
                    parse_recipe(1, &bc, &mass, &lap),
                    Signature::from_name(&sig),
                ) else {
                    continue;
                };
                let key = PackKey {
                    group: Group::of(&recipe),
                    width: r.get::<_, i64>(3).map_err(&e)? as usize,
                    signature,
                };
                existing.insert(key);
                if r.get::<_, i64>(5).map_err(&e)? != generation {
                    stale
                        .entry((key.group, key.width))
                        .or_default()
                        .push(signature);
                }
            }
        }
        for key in wanted {
            if !existing.contains(key) {
                stale
                    .entry((key.group, key.width))
                    .or_default()
                    .push(key.signature);
            }
        }
        let mut built = Vec::new();
        for ((group, width), mut signatures) in stale {
            signatures.sort();
            signatures.dedup();
            built.push((group, build_packs(&tx, group, width, &signatures, &path)?));
        }
        tx.finish().map_err(&e)?;
        let mut written = 0;
        for (group, packs) in &built {
            let refs: Vec<&Packed> = packs.iter().collect();
            if self.store_packs(*group, &refs, generation, true)? {
                written += packs.len();
            }
        }
        Ok(written)
    }

    /// Stores matrices built at `generation`, unless the rows changed since. Without `wait`, gives
    /// up at once when another connection holds the write lock.
    fn store_packs(
        &mut self,
        group: Group,
        packs: &[&Packed],
        generation_built: i64,
        wait: bool,
    ) -> Result<bool, IndexError> {
        let e = sql(&self.path, "caching signatures");
        if !wait {
            self.conn.busy_timeout(Duration::ZERO).map_err(&e)?;
        }
        let result = (|| -> rusqlite::Result<bool> {
            let tx = self
                .conn
                .transaction_with_behavior(TransactionBehavior::Immediate)?;
            if generation(&tx)? != generation_built {
                return Ok(false);
            }
            for p in packs {
                tx.execute(
                    "INSERT OR REPLACE INTO packed \
                     (bc, mass, laplacian, width, signature, generation, ids, matrix) \
                     VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8)",
                    params![
                        group.bc.name(),
                        group.mass.name(),
                        group.laplacian.name(),
                        p.width as i64,
                        p.signature.name(),
                        generation_built,
                        p.ids_bytes(),
                        p.values_bytes()
                    ],
                )?;
            }
            tx.commit()?;
            Ok(true)
        })()
        .map_err(&e);
        if !wait {
            self.conn
                .busy_timeout(Duration::from_secs(BUSY_SECONDS))
                .map_err(&e)?;
        }
        result
    }
}

/// Refuses a shape that could not be read back as a spectrum.
fn validate(s: &ShapeData) -> Result<(), IndexError> {
    let refuse = |reason: String| {
        Err(IndexError::InvalidShape {
            shape: s.path.clone(),
            reason,
        })
    };
    let n = s.eigenvalues.len();
    if n == 0 {
        return refuse("no eigenvalues".into());
    }
    if s.recipe.k > MAX_EIGENVALUES || n > s.recipe.k {
        return refuse(format!(
            "{n} eigenvalues for k = {}; an index holds at most {MAX_EIGENVALUES} and at most k",
            s.recipe.k
        ));
    }
    if let Some((i, v)) = s
        .eigenvalues
        .iter()
        .enumerate()
        .find(|(_, v)| !v.is_finite())
    {
        return refuse(format!("eigenvalue {} is {v}", i + 1));
    }
    let tolerance = 1e-9 * s.eigenvalues[n - 1].abs();
    if let Some(i) = (1..n).find(|&i| s.eigenvalues[i] < s.eigenvalues[i - 1] - tolerance) {
        return refuse(format!("the eigenvalues are not ascending at {}", i + 1));
    }
    if !(s.area.is_finite() && s.area > 0.0) {
        return refuse(format!("the area {} is not positive", s.area));
    }
    if s.content_hash.is_empty() {
        return refuse("no content hash".into());
    }
    Ok(())
}

fn insert(tx: &Connection, s: &ShapeData) -> rusqlite::Result<Added> {
    if let Some((id, path)) = find(tx, &s.content_hash, &s.recipe, s.weld)? {
        return Ok(Added::Exists { id, path });
    }
    let r = &s.recipe;
    let previous: Option<i64> = tx
        .query_row(
            "SELECT id FROM shapes WHERE path = ?1 AND k = ?2 AND bc = ?3 AND mass = ?4 \
             AND laplacian = ?5 AND weld = ?6",
            params![
                s.path,
                r.k as i64,
                r.bc.name(),
                r.mass.name(),
                r.laplacian.name(),
                s.weld
            ],
            |row| row.get(0),
        )
        .optional()?;
    if let Some(p) = previous {
        tx.execute("DELETE FROM shapes WHERE id = ?1", [p])?;
    }
    tx.execute(
        "INSERT INTO shapes (path, label, content_hash, k, bc, mass, laplacian, weld, vertices, \
         faces, area, boundary_vertices, components, count, spectrum) \
         VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, ?11, ?12, ?13, ?14, ?15)",
        params![
            s.path,
            s.label,
            s.content_hash,
            r.k as i64,
            r.bc.name(),
            r.mass.name(),
            r.laplacian.name(),
            s.weld,
            s.vertices as i64,
            s.faces as i64,
            s.area,
            s.boundary_vertices as i64,
            s.components as i64,
            s.eigenvalues.len() as i64,
            f64_bytes(&s.eigenvalues)
        ],
    )?;
    let id = tx.last_insert_rowid();
    Ok(match previous {
        Some(previous) => Added::Replaced { id, previous },
        None => Added::New { id },
    })
}

fn find(
    c: &Connection,
    content_hash: &str,
    r: &Recipe,
    weld: bool,
) -> rusqlite::Result<Option<(i64, String)>> {
    c.query_row(
        "SELECT id, path FROM shapes WHERE content_hash = ?1 AND k = ?2 AND bc = ?3 AND mass = ?4 \
         AND laplacian = ?5 AND weld = ?6",
        params![
            content_hash,
            r.k as i64,
            r.bc.name(),
            r.mass.name(),
            r.laplacian.name(),
            weld
        ],
        |row| Ok((row.get(0)?, row.get(1)?)),
    )
    .optional()
}

fn generation(c: &Connection) -> rusqlite::Result<i64> {
    c.query_row("SELECT value FROM meta WHERE key = 'generation'", [], |r| {
        r.get(0)
    })
}

fn bump_generation(c: &Connection) -> rusqlite::Result<usize> {
    c.execute(
        "UPDATE meta SET value = value + 1 WHERE key = 'generation'",
        [],
    )
}

fn get(c: &Connection, id: i64, path: &Path) -> Result<Option<Shape>, IndexError> {
    let e = sql(path, "reading the index");
    let mut stmt = c
        .prepare_cached(&format!("SELECT {COLUMNS} FROM shapes WHERE id = ?1"))
        .map_err(&e)?;
    let mut rows = stmt.query([id]).map_err(&e)?;
    match rows.next().map_err(&e)? {
        Some(row) => Ok(Some(shape(row, path)?)),
        None => Ok(None),
    }
}

/// The recipe from its stored names; `None` for a name this version does not know.
fn parse_recipe(k: i64, bc: &str, mass: &str, laplacian: &str) -> Option<Recipe> {
    Some(Recipe {
        k: usize::try_from(k).ok()?,
        bc: [BoundaryCondition::Dirichlet, BoundaryCondition::Neumann]
            .into_iter()
            .find(|b| b.name() == bc)?,
        mass: [MassKind::Lumped, MassKind::Consistent]
            .into_iter()
            .find(|m| m.name() == mass)?,
        laplacian: LaplacianKind::ALL
            .into_iter()
            .find(|l| l.name() == laplacian)?,
    })
}

/// A row of `SELECT {COLUMNS}`.
fn shape(row: &Row, path: &Path) -> Result<Shape, IndexError> {
    let e = sql(path, "reading a row");
    let id: i64 = row.get(0).map_err(&e)?;
    let bad = |reason: String| IndexError::BadRow {
        path: path.to_owned(),
        id,
        reason,
    };
    let text = |i: usize| row.get::<_, String>(i).map_err(&e);
    let (k, bc, mass, laplacian) = (
        row.get::<_, i64>(4).map_err(&e)?,
        text(5)?,
        text(6)?,
        text(7)?,
    );
    let recipe = parse_recipe(k, &bc, &mass, &laplacian)
        .ok_or_else(|| bad(format!("unknown recipe k = {k}, {bc}, {mass}, {laplacian}")))?;
    let blob = row.get_ref(14).map_err(&e)?;
    let eigenvalues = blob
        .as_blob()
        .ok()
        .and_then(f64_values)
        .ok_or_else(|| bad("the spectrum is not a blob of f64s".into()))?;
    let size = |i: usize| row.get::<_, i64>(i).map(|v| v.max(0) as usize).map_err(&e);
    Ok(Shape {
        id,
        data: ShapeData {
            path: text(1)?,
            label: row.get(2).map_err(&e)?,
            content_hash: text(3)?,
            recipe,
            weld: row.get(8).map_err(&e)?,
            vertices: size(9)?,
            faces: size(10)?,
            area: row.get(11).map_err(&e)?,
            boundary_vertices: size(12)?,
            components: size(13)?,
            eigenvalues,
        },
        added: text(15)?,
    })
}

/// The cached matrix for `key` built at `generation`: its rowid in `packed` and its row count;
/// `None` when there is none or its blobs do not agree in size (a damaged entry is rebuilt).
fn stored_pack(
    c: &Connection,
    key: &PackKey,
    generation: i64,
) -> rusqlite::Result<Option<(i64, usize)>> {
    let found: Option<(i64, i64, i64)> = c
        .query_row(
            "SELECT rowid, length(ids), length(matrix) FROM packed WHERE bc = ?1 AND mass = ?2 \
             AND laplacian = ?3 AND width = ?4 AND signature = ?5 AND generation = ?6",
            params![
                key.group.bc.name(),
                key.group.mass.name(),
                key.group.laplacian.name(),
                key.width as i64,
                key.signature.name(),
                generation
            ],
            |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?)),
        )
        .optional()?;
    Ok(found.and_then(|(rowid, ids, matrix)| {
        let rows = (ids / 8) as usize;
        (ids % 8 == 0 && matrix as usize == rows * key.width * 8).then_some((rowid, rows))
    }))
}

/// The `top` nearest of a stored matrix, read chunk by chunk (64 KiB) through SQLite's blob
/// handle, so that the query touches little fresh memory; then the ids of the hits alone.
fn scan_stored(
    c: &Connection,
    rowid: i64,
    rows: usize,
    query: &QuerySignature,
    top: usize,
) -> rusqlite::Result<Vec<Hit>> {
    let width = query.values.len();
    let matrix = c.blob_open("main", "packed", "matrix", rowid, true)?;
    let chunk_rows = (65536 / (8 * width)).max(1);
    let mut bytes = vec![0u8; chunk_rows * width * 8];
    let mut values = vec![0f64; chunk_rows * width];
    let mut nearest = Nearest::new(query, top);
    for first in (0..rows).step_by(chunk_rows) {
        let n = chunk_rows.min(rows - first);
        let (bytes, values) = (&mut bytes[..n * width * 8], &mut values[..n * width]);
        matrix.read_at_exact(bytes, first * width * 8)?;
        for (v, b) in values.iter_mut().zip(bytes.chunks_exact(8)) {
            *v = f64::from_le_bytes(b.try_into().expect("8 bytes"));
        }
        nearest.scan(values, first);
    }
    let ids = c.blob_open("main", "packed", "ids", rowid, true)?;
    nearest
        .into_sorted()
        .into_iter()
        .map(|(i, distance)| {
            let mut id = [0u8; 8];
            ids.read_at_exact(&mut id, i * 8)?;
            Ok(Hit {
                id: i64::from_le_bytes(id),
                distance,
            })
        })
        .collect()
}

/// Signature matrices of `group`'s rows with at least `width` eigenvalues, the lowest id per
/// content; rows a signature cannot take (all-zero spectra) are left out of that matrix.
fn build_packs(
    c: &Connection,
    group: Group,
    width: usize,
    signatures: &[Signature],
    path: &Path,
) -> Result<Vec<Packed>, IndexError> {
    let e = sql(path, "reading the index");
    let mut packs: Vec<Packed> = signatures.iter().map(|&s| Packed::new(s, width)).collect();
    let mut stmt = c
        .prepare(
            "SELECT id, area, spectrum FROM shapes WHERE id IN (SELECT min(id) FROM shapes \
             WHERE bc = ?1 AND mass = ?2 AND laplacian = ?3 AND count >= ?4 \
             GROUP BY content_hash) ORDER BY id",
        )
        .map_err(&e)?;
    let mut rows = stmt
        .query(params![
            group.bc.name(),
            group.mass.name(),
            group.laplacian.name(),
            width as i64
        ])
        .map_err(&e)?;
    while let Some(r) = rows.next().map_err(&e)? {
        let id: i64 = r.get(0).map_err(&e)?;
        let area: f64 = r.get(1).map_err(&e)?;
        let blob = r.get_ref(2).map_err(&e)?;
        let eigenvalues =
            blob.as_blob()
                .ok()
                .and_then(f64_values)
                .ok_or_else(|| IndexError::BadRow {
                    path: path.to_owned(),
                    id,
                    reason: "the spectrum is not a blob of f64s".into(),
                })?;
        for p in &mut packs {
            let _ = p.push(id, &eigenvalues, area);
        }
    }
    Ok(packs)
}

/// What the index holds, one recipe per entry: "dirichlet/lumped/cotan k = 50: 440 shapes".
fn held(c: &Connection) -> rusqlite::Result<String> {
    let mut stmt = c.prepare(
        "SELECT bc, mass, laplacian, k, count(*) FROM shapes GROUP BY bc, mass, laplacian, k",
    )?;
    let parts = stmt
        .query_map([], |r| {
            Ok(format!(
                "{}/{}/{} k = {}: {} shapes",
                r.get::<_, String>(0)?,
                r.get::<_, String>(1)?,
                r.get::<_, String>(2)?,
                r.get::<_, i64>(3)?,
                r.get::<_, i64>(4)?
            ))
        })?
        .collect::<rusqlite::Result<Vec<_>>>()?;
    Ok(if parts.is_empty() {
        "no shapes".into()
    } else {
        parts.join("; ")
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let p = std::env::temp_dir().join(format!("retrieve-unit-{}-{name}", std::process::id()));
        for suffix in ["", "-wal", "-shm"] {
            let _ = std::fs::remove_file(format!("{}{suffix}", p.display()));
        }
        p
    }

    /// A Weyl-like spectrum of a closed shape of area `area`, shaped by `seed`.
    fn spectrum(area: f64, seed: f64, k: usize) -> Vec<f64> {
        let mut l: Vec<f64> = (0..k)
            .map(|n| {
                let n = n as f64;
                4.0 * std::f64::consts::PI * n / area * (1.0 + 0.05 * (seed * (n + 1.0)).sin())
            })
            .collect();
        l.sort_by(f64::total_cmp);
        l[0] = 0.0;
        l
    }

    struct Owned {
        path: String,
        hash: String,
        area: f64,
        l: Vec<f64>,
        label: Option<String>,
    }

    impl Owned {
        fn new(i: usize, area: f64) -> Self {
            Owned {
                path: format!("/shapes/{i:03}.ply"),
                hash: content_hash(format!("shape {i} {area}").as_bytes()),
                area,
                l: spectrum(area, 0.3 + i as f64 * 0.37, 50),
                label: Some(format!("person{}", i % 3)),
            }
        }

        fn shape(&self) -> ShapeData {
            ShapeData {
                path: self.path.clone(),
                label: self.label.clone(),
                content_hash: self.hash.clone(),
                recipe: Recipe {
                    k: 50,
                    ..Recipe::default()
                },
                weld: true,
                vertices: 1000,
                faces: 1996,
                area: self.area,
                boundary_vertices: 0,
                components: 1,
                eigenvalues: self.l.clone(),
            }
        }
    }

    fn query(l: &[f64], area: Option<f64>, signature: Signature) -> Query<'_> {
        Query {
            eigenvalues: l,
            recipe: Recipe::default(),
            area,
            signature,
            weights: None,
        }
    }

    #[test]
    fn add_list_and_duplicates() {
        let path = scratch("add.db");
        let mut index = ShapeIndex::create(&path).unwrap();
        let shapes: Vec<Owned> = (0..5).map(|i| Owned::new(i, 1.0 + i as f64)).collect();
        for (i, s) in shapes.iter().enumerate() {
            assert_eq!(
                index.add(&s.shape()).unwrap(),
                Added::New { id: i as i64 + 1 }
            );
        }
        let generation_before = generation(&index.conn).unwrap();
        // The same content and recipe again, even from another path: nothing changes.
        let mut again = shapes[2].shape();
        let other = "/elsewhere/copy.ply".to_string();
        again.path = other;
        assert_eq!(
            index.add(&again).unwrap(),
            Added::Exists {
                id: 3,
                path: shapes[2].path.clone()
            }
        );
        assert_eq!(generation(&index.conn).unwrap(), generation_before);
        assert_eq!(index.len().unwrap(), 5);
        // Another recipe of the same content is another row.
        let mut k20 = shapes[2].shape();
        k20.recipe.k = 20;
        let l20 = shapes[2].l[..20].to_vec();
        k20.eigenvalues = l20;
        assert_eq!(index.add(&k20).unwrap(), Added::New { id: 6 });
        // The same path with new content replaces its row.
        let edited = Owned {
            hash: content_hash(b"edited"),
            ..Owned::new(1, 9.0)
        };
        assert_eq!(
            index.add(&edited.shape()).unwrap(),
            Added::Replaced { id: 7, previous: 2 }
        );
        drop(index);
        // Everything reads back bit for bit after reopening.
        let index = ShapeIndex::open(&path).unwrap();
        let rows = index.list().unwrap();
        assert_eq!(
            rows.iter().map(|r| r.id).collect::<Vec<_>>(),
            [1, 3, 4, 5, 6, 7]
        );
        let r = index.get(4).unwrap().unwrap();
        assert_eq!(r.data.eigenvalues, shapes[3].l);
        assert_eq!(r.data.label.as_deref(), Some("person0"));
        assert_eq!((r.data.area, r.data.recipe.k, r.data.weld), (4.0, 50, true));
        assert_eq!(rows[5].data.eigenvalues, edited.l);
        let info = index.info(true).unwrap();
        assert_eq!(
            (info.shapes, info.labels, info.distinct_contents),
            (6, 3, 5)
        );
        assert_eq!(info.integrity.as_deref(), Some("ok"));
        assert_eq!(info.journal_mode, "wal");
    }

    #[test]
    fn invalid_shapes_are_refused_before_writing() {
        let path = scratch("invalid.db");
        let mut index = ShapeIndex::create(&path).unwrap();
        let s = Owned::new(0, 1.0);
        let mut bad = s.l.clone();
        bad[3] = f64::NAN;
        let mut shape = s.shape();
        shape.eigenvalues = bad;
        assert!(matches!(
            index.add(&shape),
            Err(IndexError::InvalidShape { .. })
        ));
        let descending: Vec<f64> = s.l.iter().rev().copied().collect();
        shape.eigenvalues = descending;
        let message = index.add(&shape).unwrap_err().to_string();
        assert!(message.contains("not ascending"), "{message}");
        // A batch with one bad shape writes none of them.
        let good = Owned::new(1, 1.0);
        assert!(index.add_all(&[good.shape(), shape]).is_err());
        assert_eq!(index.len().unwrap(), 0);
    }

    #[test]
    fn a_reader_sees_one_committed_state_while_a_write_is_open() {
        let path = scratch("concurrent.db");
        let mut writer = ShapeIndex::create(&path).unwrap();
        let shapes: Vec<Owned> = (0..6)
            .map(|i| Owned::new(i, 1.0 + 0.1 * i as f64))
            .collect();
        for s in &shapes[..3] {
            writer.add(&s.shape()).unwrap();
        }
        let mut reader = ShapeIndex::open(&path).unwrap();
        let before = reader.list().unwrap();
        {
            let tx = writer
                .conn
                .transaction_with_behavior(TransactionBehavior::Immediate)
                .unwrap();
            for s in &shapes[3..] {
                insert(&tx, &s.shape()).unwrap();
            }
            bump_generation(&tx).unwrap();
            // The write is open: the reader lists, gets and searches the committed state only.
            assert_eq!(reader.list().unwrap(), before);
            assert!(reader.get(4).unwrap().is_none());
            let l = &shapes[4].l[..20];
            let found = reader
                .search(&query(l, Some(shapes[4].area), Signature::Area), 10)
                .unwrap();
            assert_eq!(found.searched, 3);
            // A second writer waits for the lock rather than interleaving.
            let mut second = ShapeIndex::open(&path).unwrap();
            second.conn.busy_timeout(Duration::from_millis(50)).unwrap();
            let late = Owned::new(9, 3.0);
            let err = second.add(&late.shape()).unwrap_err();
            assert!(matches!(err, IndexError::Busy { .. }), "{err}");
            tx.commit().unwrap();
        }
        assert_eq!(reader.list().unwrap().len(), 6);
        let l = &shapes[4].l[..20];
        let found = reader
            .search(&query(l, Some(shapes[4].area), Signature::Area), 1)
            .unwrap();
        assert_eq!((found.searched, found.matches[0].shape.id), (6, 5));
        assert!(found.rebuilt);
    }

    #[test]
    fn an_uncommitted_write_leaves_nothing() {
        let path = scratch("rollback.db");
        let mut index = ShapeIndex::create(&path).unwrap();
        index.add(&Owned::new(0, 1.0).shape()).unwrap();
        {
            let tx = index
                .conn
                .transaction_with_behavior(TransactionBehavior::Immediate)
                .unwrap();
            insert(&tx, &Owned::new(1, 1.0).shape()).unwrap();
            // Dropped without commit: what a crash mid-transaction amounts to.
        }
        drop(index);
        let index = ShapeIndex::open(&path).unwrap();
        assert_eq!(index.list().unwrap().len(), 1);
    }

    #[test]
    fn search_finds_the_shape_and_caches_the_matrix() {
        let path = scratch("search.db");
        let mut index = ShapeIndex::create(&path).unwrap();
        // More rows than one 64 KiB chunk of the stored scan holds (409 at n = 20).
        let shapes: Vec<Owned> = (0..1000)
            .map(|i| Owned::new(i, 0.5 + 0.01 * i as f64))
            .collect();
        let all: Vec<ShapeData> = shapes.iter().map(Owned::shape).collect();
        index.add_all(&all).unwrap();
        assert_eq!(
            index
                .refresh_packs(&PackKey::defaults(&all[0].recipe))
                .unwrap(),
            Signature::ALL.len()
        );
        let target = &shapes[17];
        // The same shape at twice the size: λ / 4, A · 4. Area and log see through it, raw not.
        let scaled: Vec<f64> = target.l[..20].iter().map(|x| x / 4.0).collect();
        for signature in [Signature::Area, Signature::Log] {
            let found = index
                .search(&query(&scaled, Some(target.area * 4.0), signature), 5)
                .unwrap();
            assert!(
                !found.rebuilt,
                "{signature:?}: the refreshed matrix is current"
            );
            assert_eq!(found.matches[0].shape.id, 18, "{signature:?}");
            assert!(found.matches[0].distance < 1e-9);
            assert_eq!(found.matches.len(), 5);
            assert!(found
                .matches
                .windows(2)
                .all(|w| w[0].distance <= w[1].distance));
        }
        let raw = index
            .search(&query(&scaled, None, Signature::Raw), 5)
            .unwrap();
        // Raw keeps the size: the copy at another scale is not the nearest.
        assert!(!raw.rebuilt && raw.matches[0].shape.id != 18);
        // A matrix that is not cached is built by the query and stored: the next one scans it.
        let narrow = query(&scaled[..10], None, Signature::Raw);
        let first = index.search(&narrow, 5).unwrap();
        let again = index.search(&narrow, 5).unwrap();
        assert!(first.rebuilt && !again.rebuilt);
        assert_eq!(again.matches, first.matches);
        // A change makes every matrix stale; refresh rebuilds them all (the defaults, the narrow one).
        index.remove(Target::Id(18)).unwrap();
        assert_eq!(index.refresh_packs(&[]).unwrap(), Signature::ALL.len() + 1);
        let found = index
            .search(&query(&scaled, Some(target.area * 4.0), Signature::Log), 1)
            .unwrap();
        assert!(!found.rebuilt);
        assert_ne!(found.matches[0].shape.id, 18);
        assert_eq!(found.searched, 999);
        // A union has no area.
        let err = index
            .search(&query(&scaled, None, Signature::Area), 1)
            .unwrap_err();
        assert!(
            err.to_string().contains("--signature relative") && err.to_string().contains("log"),
            "{err}"
        );
        // More eigenvalues than any row holds.
        let long = spectrum(1.0, 0.5, 60);
        let err = index
            .search(&query(&long, None, Signature::Log), 1)
            .unwrap_err();
        assert!(
            err.to_string().contains("at least 60 eigenvalues")
                && err.to_string().contains("k = 50"),
            "{err}"
        );
    }

    #[test]
    fn remove_by_id_and_by_directory() {
        let path = scratch("remove.db");
        let mut index = ShapeIndex::create(&path).unwrap();
        let shapes: Vec<Owned> = (0..4).map(|i| Owned::new(i, 1.0)).collect();
        index
            .add_all(&shapes.iter().map(Owned::shape).collect::<Vec<_>>())
            .unwrap();
        let mut elsewhere = Owned::new(9, 1.0);
        elsewhere.path = "/shapesx/009.ply".into();
        index.add(&elsewhere.shape()).unwrap();
        assert_eq!(
            index.remove(Target::Id(2)).unwrap(),
            [(2, "/shapes/001.ply".to_string())]
        );
        assert!(index.remove(Target::Id(2)).unwrap().is_empty());
        let removed = index.remove(Target::Path("/shapes/")).unwrap();
        assert_eq!(removed.iter().map(|r| r.0).collect::<Vec<_>>(), [1, 3, 4]);
        // "/shapes" is not a prefix of "/shapesx/...".
        assert_eq!(index.len().unwrap(), 1);
        assert_eq!(
            index
                .remove(Target::Path("/shapesx/009.ply"))
                .unwrap()
                .len(),
            1
        );
    }

    #[test]
    fn foreign_damaged_and_newer_files_are_refused() {
        // Not SQLite at all.
        let junk = scratch("junk.db");
        let bytes: Vec<u8> = (0..8192u32)
            .map(|i| (i.wrapping_mul(2654435761) >> 13) as u8)
            .collect();
        std::fs::write(&junk, &bytes).unwrap();
        for result in [ShapeIndex::open(&junk), ShapeIndex::create(&junk)] {
            let err = result.err().unwrap();
            assert!(matches!(err, IndexError::NotADatabase { .. }), "{err}");
        }
        assert_eq!(
            std::fs::read(&junk).unwrap(),
            bytes,
            "a refused file is left alone"
        );
        // Another program's SQLite database.
        let other = scratch("other.db");
        Connection::open(&other)
            .unwrap()
            .execute_batch("CREATE TABLE songs (title TEXT)")
            .unwrap();
        let err = ShapeIndex::create(&other).err().unwrap();
        assert!(matches!(err, IndexError::Foreign { .. }), "{err}");
        // Missing and empty.
        let missing = scratch("missing.db");
        assert!(matches!(
            ShapeIndex::open(&missing),
            Err(IndexError::Missing { .. })
        ));
        std::fs::write(&missing, b"").unwrap();
        assert!(matches!(
            ShapeIndex::open(&missing),
            Err(IndexError::Foreign { .. })
        ));
        assert!(ShapeIndex::create(&missing).is_ok());
        // A newer schema.
        let newer = scratch("newer.db");
        ShapeIndex::create(&newer).unwrap();
        Connection::open(&newer)
            .unwrap()
            .pragma_update(None, "user_version", SCHEMA_VERSION + 1)
            .unwrap();
        for result in [ShapeIndex::open(&newer), ShapeIndex::create(&newer)] {
            let err = result.err().unwrap();
            assert!(
                matches!(
                    err,
                    IndexError::NewerSchema {
                        found: 2,
                        known: 1,
                        ..
                    }
                ),
                "{err}"
            );
            assert!(err.to_string().contains("use a newer specunion"));
        }
    }

    #[test]
    fn a_truncated_file_is_reported_as_damaged() {
        let path = scratch("truncated.db");
        {
            let mut index = ShapeIndex::create(&path).unwrap();
            let shapes: Vec<Owned> = (0..300).map(|i| Owned::new(i, 1.0)).collect();
            index
                .add_all(&shapes.iter().map(Owned::shape).collect::<Vec<_>>())
                .unwrap();
        } // closed: the WAL is checkpointed into the file
        let bytes = std::fs::read(&path).unwrap();
        assert!(bytes.len() > 100_000);
        std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
        let err = ShapeIndex::open(&path)
            .and_then(|i| i.list())
            .err()
            .unwrap();
        assert!(matches!(err, IndexError::Corrupt { .. }), "{err}");
        assert!(err.to_string().contains("damaged"), "{err}");
    }
}
