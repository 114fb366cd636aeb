//! The viewer's data against the arrays it is read from: the plots' synthetic scene (three
//! vehicles whose satisfaction sets are heading-dependent disks on an (x, y, θ) grid, written by
//! the real results writer), read back independently of the viewer.

use super::data::{LayerKind, ResultsView, Slice, export_stride, pack_mask};
use crate::results::{Manifest, TubeKind, read_manifest};
use ndarray::{Array2, ArrayD};
use std::io::Read as _;
use std::path::Path;

fn scene() -> (tempfile::TempDir, ResultsView) {
    let dir = tempfile::tempdir().expect("tempdir");
    crate::plot::tests::write_scene(dir.path());
    let view = ResultsView::open(dir.path()).expect("the viewer opens the scene");
    (dir, view)
}

fn tube(dir: &Path, m: &Manifest, vehicle: &str, kind: TubeKind) -> ArrayD<f32> {
    m.load_tube(dir, m.tube(vehicle, kind).expect("listed")).expect("readable")
}

fn bits(mask: &[u8], n: usize) -> Vec<bool> {
    (0..n).map(|i| mask[i / 8] >> (i % 8) & 1 == 1).collect()
}

/// The masks of one frame, by layer.
fn layers(view: &ResultsView, frame: &[u8]) -> Vec<Vec<bool>> {
    let [nx, ny] = view.manifest.xy_shape();
    frame.chunks(view.mask_bytes()).map(|m| bits(m, nx * ny)).collect()
}

#[test]
fn masks_are_one_bit_per_cell_in_c_order() {
    let a = Array2::from_shape_fn((3, 5), |(i, j)| {
        if (i, j) == (0, 0) || (i, j) == (1, 2) || (i, j) == (2, 4) { -1.0 } else { 1.0 }
    });
    let mut with_nan = a.clone();
    with_nan[(0, 1)] = f32::NAN;
    with_nan[(0, 2)] = 0.0;
    let m = pack_mask(&a.view());
    assert_eq!(m.len(), 2);
    let set: Vec<usize> = bits(&m, 15).iter().enumerate().filter(|(_, b)| **b).map(|(i, _)| i).collect();
    assert_eq!(set, vec![0, 7, 14]);
    // Zero is inside, NaN is not.
    let set: Vec<usize> = bits(&pack_mask(&with_nan.view()), 15)
        .iter()
        .enumerate()
        .filter(|(_, b)| **b)
        .map(|(i, _)| i)
        .collect();
    assert_eq!(set, vec![0, 2, 7, 14]);
}

#[test]
fn frames_are_the_saved_arrays_projected_or_sliced() {
    let (dir, view) = scene();
    let m = read_manifest(dir.path()).expect("manifest");
    let [nx, ny] = m.xy_shape();
    let names: Vec<(String, LayerKind)> = view.layers().into_iter().map(|l| (l.vehicle, l.kind)).collect();
    assert_eq!(names.len(), 3 + 2, "a satisfaction layer each, danger for V2 and V3: {names:?}");
    let n_theta = m.axes[2].count;
    let mut slices_differ = false;
    for t in [0, 4, m.times.len() - 1] {
        let projected = layers(&view, &view.frame(t, &Slice(vec![None])).expect("frame"));
        for k in 0..n_theta {
            let sliced = layers(&view, &view.frame(t, &Slice(vec![Some(k)])).expect("frame"));
            for (i, (vehicle, kind)) in names.iter().enumerate() {
                let expect = |slice: Option<usize>| -> Vec<bool> {
                    let mut out = vec![false; nx * ny];
                    match kind {
                        LayerKind::Satisfaction => {
                            let a = tube(dir.path(), &m, vehicle, TubeKind::Satisfaction);
                            for ix in 0..nx {
                                for iy in 0..ny {
                                    out[ix * ny + iy] = match slice {
                                        Some(k) => a[[t, ix, iy, k]] <= 0.0,
                                        None => (0..n_theta).any(|k| a[[t, ix, iy, k]] <= 0.0),
                                    };
                                }
                            }
                        }
                        LayerKind::Danger | LayerKind::Corridor => {
                            let tk = if *kind == LayerKind::Danger {
                                TubeKind::Danger
                            } else {
                                TubeKind::CorridorCells
                            };
                            let a = tube(dir.path(), &m, vehicle, tk);
                            for ix in 0..nx {
                                for iy in 0..ny {
                                    out[ix * ny + iy] = a[[t, ix, iy]] <= 0.0;
                                }
                            }
                        }
                    }
                    out
                };
                assert_eq!(projected[i], expect(None), "{vehicle} {kind:?} at sample {t}, projected");
                assert_eq!(sliced[i], expect(Some(k)), "{vehicle} {kind:?} at sample {t}, θ node {k}");
                if *kind == LayerKind::Satisfaction && sliced[i] != projected[i] {
                    slices_differ = true;
                }
                if *kind != LayerKind::Satisfaction {
                    assert_eq!(sliced[i], projected[i], "only the satisfaction layers are sliced");
                }
            }
        }
    }
    assert!(slices_differ, "the scene's θ slices differ from its projection (else this test proves nothing)");
    assert!(view.frame(m.times.len(), &Slice(vec![None])).is_err(), "a sample past the end");
}

#[test]
fn slices_are_parsed_by_axis_name_or_index_and_checked() {
    let (_dir, view) = scene();
    assert_eq!(view.parse_slice("").expect("empty"), Slice(vec![None]));
    assert_eq!(view.parse_slice("theta:3").expect("by name"), Slice(vec![Some(3)]));
    assert_eq!(view.parse_slice("2:7").expect("by index"), Slice(vec![Some(7)]));
    for (bad, says) in [
        ("theta:8", "past its end"),
        ("x:1", "is not an axis that can be sliced"),
        ("theta", "axis:index"),
        ("theta:-1", "node index"),
    ] {
        let e = view.parse_slice(bad).expect_err(bad).0;
        assert!(e.contains(says), "{bad}: {e}");
    }
}

#[test]
fn a_query_without_the_scenario_file_says_why() {
    let (_dir, view) = scene();
    // The synthetic report names a file that does not exist: everything but queries is shown.
    let e = view.query("V1", 0, [0.0, 0.5], &Slice(vec![None])).expect_err("no model").0;
    assert!(e.contains("queries are not available"), "{e}");
    assert!(view.scene()["vehicles"][0]["query"].as_str().is_some_and(|s| !s.is_empty()));
    let e = view.query("V9", 0, [0.0, 0.5], &Slice(vec![None])).expect_err("no such vehicle").0;
    assert!(e.contains("V9"), "{e}");
}

#[test]
fn the_export_embeds_every_frame_and_single_axis_slice() {
    let (_dir, view) = scene();
    let html = super::export(&view).expect("export");
    assert!(
        !html.contains("src=\"viewer.js\"") && !html.contains("href=\"viewer.css\""),
        "no external assets"
    );
    assert!(!html.contains("http://") && !html.contains("https://"), "nothing fetched from a network");
    // The boot object parses, and its masks decompress to what the viewer computes.
    let start = html.find("window.ISLC_BOOT = ").expect("boot") + "window.ISLC_BOOT = ".len();
    let end = start + html[start..].find(";</script>").expect("end of boot");
    let boot: serde_json::Value =
        serde_json::from_str(&html[start..end].replace("<\\/", "</")).expect("JSON");
    let packed = base64::Engine::decode(
        &base64::engine::general_purpose::STANDARD,
        boot["masks"].as_str().expect("masks"),
    )
    .expect("base64");
    let mut masks = Vec::new();
    flate2::read::ZlibDecoder::new(&packed[..]).read_to_end(&mut masks).expect("zlib");
    assert_eq!(masks.len() as u64, boot["masks_bytes"].as_u64().expect("size"));
    let axes = view.slice_axes();
    let mb = view.mask_bytes();
    let per_sample: usize = view.layers().iter().map(|l| export_stride(l.kind, &axes)).sum();
    assert_eq!(masks.len(), per_sample * view.manifest.times.len() * mb);
    for t in 0..view.manifest.times.len() {
        for k in [None, Some(0), Some(5)] {
            let frame = view.frame(t, &Slice(vec![k])).expect("frame");
            let mut at = t * per_sample;
            for (i, l) in view.layers().iter().enumerate() {
                let offset = match (l.kind, k) {
                    (LayerKind::Satisfaction, Some(k)) => at + 1 + k,
                    _ => at,
                };
                assert_eq!(
                    &masks[offset * mb..(offset + 1) * mb],
                    &frame[i * mb..(i + 1) * mb],
                    "sample {t}, layer {i}, {k:?}"
                );
                at += export_stride(l.kind, &axes);
            }
        }
    }
}
