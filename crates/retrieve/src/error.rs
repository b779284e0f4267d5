//! What can go wrong with an index file. Every message names the file and says what to do.

use std::path::PathBuf;

use crate::signature::SignatureError;

/// Any failure of the retrieve crate.
#[derive(Debug, thiserror::Error)]
pub enum IndexError {
    #[error(
        "{}: no such index; create one with `specunion index add --db {} MESH...`",
        path.display(),
        path.display()
    )]
    Missing { path: PathBuf },
    #[error("{}: not an SQLite database, so not a specunion index ({detail})", path.display())]
    NotADatabase { path: PathBuf, detail: String },
    #[error(
        "{}: the index is damaged ({detail}); restore it from a backup or build it again with \
         `specunion index add`",
        path.display()
    )]
    Corrupt { path: PathBuf, detail: String },
    #[error("{}: not a specunion index ({reason})", path.display())]
    Foreign { path: PathBuf, reason: String },
    #[error(
        "{}: the index has schema version {found}, newer than this specunion reads (version \
         {known}); use a newer specunion",
        path.display()
    )]
    NewerSchema {
        path: PathBuf,
        found: i64,
        known: i64,
    },
    #[error(
        "{}: another process has held the index's write lock for over {seconds} s; try again when \
         it has finished",
        path.display()
    )]
    Busy { path: PathBuf, seconds: u64 },
    #[error("{}: row {id}: {reason}", path.display())]
    BadRow {
        path: PathBuf,
        id: i64,
        reason: String,
    },
    #[error("{}: {what}: {source}", path.display())]
    Sqlite {
        path: PathBuf,
        what: &'static str,
        source: rusqlite::Error,
    },
    /// A shape refused before anything is written.
    #[error("{shape}: not added: {reason}")]
    InvalidShape { shape: String, reason: String },
    #[error(
        "{}: no shape in the index is comparable with the query ({wanted}); the index holds: {held}",
        path.display()
    )]
    NothingComparable {
        path: PathBuf,
        wanted: String,
        held: String,
    },
    #[error("the query: {0}")]
    Query(#[from] SignatureError),
}

/// How long a connection waits for another's write lock before [`IndexError::Busy`].
pub const BUSY_SECONDS: u64 = 10;

/// A classifier of rusqlite errors for `path`: damaged and foreign files, locks, the rest as
/// [`IndexError::Sqlite`] with `what` was being done.
pub fn sql(path: &std::path::Path, what: &'static str) -> impl Fn(rusqlite::Error) -> IndexError {
    let path = path.to_owned();
    move |source| {
        use rusqlite::ErrorCode;
        let path = path.clone();
        let detail = || source.to_string();
        match source.sqlite_error_code() {
            Some(ErrorCode::NotADatabase) => IndexError::NotADatabase {
                path,
                detail: detail(),
            },
            Some(ErrorCode::DatabaseCorrupt) => IndexError::Corrupt {
                path,
                detail: detail(),
            },
            Some(ErrorCode::DatabaseBusy | ErrorCode::DatabaseLocked) => IndexError::Busy {
                path,
                seconds: BUSY_SECONDS,
            },
            _ => IndexError::Sqlite { path, what, source },
        }
    }
}
