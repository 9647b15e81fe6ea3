//! The run viewer: one self-contained HTML file (no network) that animates a sandbox run.

use crate::error::{Error, Result};
use std::path::Path;

const TEMPLATE: &str = include_str!("viewer.html");

/// The HTML page with `data` (the viewer's JSON) embedded.
pub fn page(data: &impl serde::Serialize) -> Result<String> {
    let json = serde_json::to_string(data).map_err(|e| Error::Other(e.to_string()))?;
    // inside <script type="application/json"> only "</" could end the element early
    Ok(TEMPLATE.replace("__DATA__", &json.replace("</", "<\\/")))
}

pub fn write(path: &Path, data: &impl serde::Serialize) -> Result<()> {
    super::write_atomic(path, page(data)?.as_bytes())
}
