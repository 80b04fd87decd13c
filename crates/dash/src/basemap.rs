//! An offline basemap: raster tiles from an MBTiles file the user brings (an SQLite database with a
//! `metadata` table and a `tiles` table of zoom / column / TMS row / image; the MBTiles 1.3 spec).

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use rusqlite::{Connection, OpenFlags, OptionalExtension};
use serde::Serialize;

/// What the page needs to know of a basemap.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Info {
    pub min_zoom: u8,
    pub max_zoom: u8,
    /// `png`, `jpg` or `webp`.
    pub format: String,
}

#[derive(Debug, thiserror::Error)]
pub enum BasemapError {
    #[error("--basemap {path}: {what}")]
    Invalid { path: PathBuf, what: String },
}

/// An open MBTiles file. SQLite connections are not shared between threads, so tile reads take turns
/// (each is one indexed lookup, well under a millisecond).
pub struct Basemap {
    db: Mutex<Connection>,
    info: Info,
}

impl std::fmt::Debug for Basemap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Basemap").field("info", &self.info).finish_non_exhaustive()
    }
}

impl Basemap {
    /// Opens `path` read-only and checks that it is a raster MBTiles file with at least one tile.
    pub fn open(path: &Path) -> Result<Self, BasemapError> {
        let invalid = |what: String| BasemapError::Invalid { path: path.to_path_buf(), what };
        if !path.is_file() {
            return Err(invalid("no such file".into()));
        }
        let db = Connection::open_with_flags(
            path,
            OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX,
        )
        .map_err(|e| invalid(format!("cannot open it as SQLite: {e}")))?;
        let sql = |e: rusqlite::Error| invalid(format!("not an MBTiles file ({e})"));
        let meta = |name: &str| -> Result<Option<String>, BasemapError> {
            db.query_row("SELECT value FROM metadata WHERE name = ?1", [name], |r| r.get::<_, String>(0))
                .optional()
                .map_err(sql)
        };
        let format = meta("format")?.unwrap_or_else(|| "png".into()).to_ascii_lowercase();
        let format = match format.as_str() {
            "png" | "webp" => format,
            "jpg" | "jpeg" => "jpg".into(),
            "pbf" | "mvt" => {
                return Err(invalid(
                    "holds vector tiles (format pbf); the live map draws raster tiles (png, jpg or webp)"
                        .into(),
                ));
            }
            other => return Err(invalid(format!("tile format {other:?}: expected png, jpg or webp"))),
        };
        let (count, lo, hi): (i64, Option<i64>, Option<i64>) = db
            .query_row("SELECT count(*), min(zoom_level), max(zoom_level) FROM tiles", [], |r| {
                Ok((r.get(0)?, r.get(1)?, r.get(2)?))
            })
            .map_err(sql)?;
        let (Some(lo), Some(hi)) = (lo, hi) else {
            return Err(invalid("has no tiles".into()));
        };
        let zoom = |z: i64| u8::try_from(z).ok().filter(|&z| z <= 24);
        let (Some(min_zoom), Some(max_zoom)) = (zoom(lo), zoom(hi)) else {
            return Err(invalid(format!("zoom levels {lo}..{hi}: expected 0..24")));
        };
        tracing::info!(tiles = count, min_zoom, max_zoom, %format, "basemap {}", path.display());
        Ok(Self { db: Mutex::new(db), info: Info { min_zoom, max_zoom, format } })
    }

    pub fn info(&self) -> &Info {
        &self.info
    }

    /// The `Content-Type` of this basemap's tiles.
    pub fn content_type(&self) -> &'static str {
        match self.info.format.as_str() {
            "jpg" => "image/jpeg",
            "webp" => "image/webp",
            _ => "image/png",
        }
    }

    /// The tile at zoom `z`, column `x`, row `y` counted from the north (XYZ, as web maps number
    /// them); MBTiles counts rows from the south (TMS). `None` when there is no such tile.
    pub fn tile(&self, z: u8, x: u32, y: u32) -> Result<Option<Vec<u8>>, rusqlite::Error> {
        let rows = 1u64 << z.min(31);
        if u64::from(x) >= rows || u64::from(y) >= rows {
            return Ok(None);
        }
        let tms_row = rows - 1 - u64::from(y);
        let db = self.db.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
        db.query_row(
            "SELECT tile_data FROM tiles WHERE zoom_level = ?1 AND tile_column = ?2 AND tile_row = ?3",
            rusqlite::params![z, x, tms_row as i64],
            |r| r.get(0),
        )
        .optional()
    }
}
