//! `islc view`: the viewer of a results directory and of the live manager, one page in the
//! browser (`docs/src/commands/view.md`).
//!
//! - [`data`]: a results directory read for the viewer (through the results module's guard):
//!   every layer's x–y mask per output sample, sliced or projected, the scene and `islc query`'s
//!   answer at a point;
//! - [`http`]: its endpoints, served by the manager's HTTP stack ([`crate::serve::http`]);
//! - this module: the page (HTML, script and style embedded in the binary) and the
//!   self-contained export of `islc view DIR --export FILE`.
//!
//! The page is one script without dependencies: it draws on a canvas, and reads a mask as one
//! bit per x–y cell ([`data::pack_mask`]). It runs in three modes, chosen by the boot object the
//! HTML carries: `results` (fetches `/api/...`), `export` (everything embedded, the masks
//! compressed with zlib's deflate and decoded by the browser's own `DecompressionStream`), and
//! `manager` (the page `islc serve` answers at `/`, polling the manager's endpoints).

pub mod data;
pub mod http;

use std::io::Write as _;

use serde_json::{Value, json};

pub use data::ResultsView;

/// The page's HTML, with the places of the style, the boot object and the script.
pub const INDEX: &str = include_str!("assets/index.html");
/// The page's script.
pub const SCRIPT: &str = include_str!("assets/viewer.js");
/// The page's style.
pub const STYLE: &str = include_str!("assets/viewer.css");

/// JSON inside a `<script>` element: `</` cannot end the element early.
fn script_json(v: &Value) -> String {
    serde_json::to_string(v).unwrap_or_else(|_| "null".into()).replace("</", "<\\/")
}

/// The page for `boot` (`{"mode": "results" | "manager" | "export", ...}`), with the script and
/// style linked (`viewer.js`, `viewer.css`, served beside it) or, `inline`, inside it.
pub fn page(boot: &Value, inline: bool) -> String {
    let (style, script) = if inline {
        (format!("<style>\n{STYLE}</style>"), format!("<script>\n{}</script>", SCRIPT.replace("</", "<\\/")))
    } else {
        (
            "<link rel=\"stylesheet\" href=\"viewer.css\">".to_string(),
            "<script src=\"viewer.js\"></script>".to_string(),
        )
    };
    INDEX
        .replace("<!--STYLE-->", &style)
        .replace("<!--BOOT-->", &format!("<script>window.ISLC_BOOT = {};</script>", script_json(boot)))
        .replace("<!--SCRIPT-->", &script)
}

/// The self-contained page of `islc view DIR --export FILE`: the scene, the trajectories and
/// every mask [`ResultsView::export_masks`] gives, compressed; opens offline, without a server.
pub fn export(view: &ResultsView) -> std::io::Result<String> {
    let masks = view.export_masks();
    let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::best());
    z.write_all(&masks)?;
    let packed = z.finish()?;
    let mut scene = view.scene();
    scene["mode"] = json!("export");
    let boot = json!({
        "mode": "export",
        "scene": scene,
        "trajectories": view.trajectories(),
        "masks": data::base64(&packed),
        "masks_bytes": masks.len(),
    });
    Ok(page(&boot, true))
}

#[cfg(test)]
mod tests;
