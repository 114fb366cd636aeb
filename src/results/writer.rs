//! Writing and reading a results directory: atomic files, background tube writes, space checks.

use std::fs;
use std::io::{self, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use ndarray::{ArrayD, ArrayView2, ArrayView3, ArrayViewD};
use ndarray_npy::{ReadNpyExt, WriteNpyExt};
use serde::Deserialize;

use super::*;

/// Writes a results directory: arrays as they are computed, then manifest and report.
#[derive(Debug)]
pub struct ResultsWriter {
    dir: PathBuf,
    manifest: Manifest,
    /// The background writer of [`ResultsWriter::write_tube_shared`], when started.
    background: Option<Background>,
}

/// A thread writing queued tubes, so that writing results overlaps the next vehicle's passes.
#[derive(Debug)]
pub(super) struct Background {
    tx: std::sync::mpsc::SyncSender<(String, Arc<ArrayD<f32>>)>,
    handle: std::thread::JoinHandle<Result<(), OutputError>>,
}

/// Tubes queued for the background writer beyond the one being written (bounds the memory the
/// queue holds: on the reference grid a tube is 468 MB).
pub(super) const WRITE_QUEUE: usize = 2;

impl ResultsWriter {
    /// Creates `dir` (and parents) and removes a `manifest.json` and `report.json` left by an
    /// earlier run, so a run that fails half-way never leaves a manifest naming this run's files.
    pub fn create(
        dir: &Path,
        axes: Vec<AxisInfo>,
        position_axes: [usize; 2],
        times: Vec<f64>,
        vehicles: Vec<String>,
    ) -> Result<ResultsWriter, OutputError> {
        let manifest = Manifest {
            format_version: RESULTS_FORMAT_VERSION,
            islc_version: env!("CARGO_PKG_VERSION").to_string(),
            axes,
            position_axes,
            times,
            vehicles,
            tubes: Vec::new(),
            regions: Vec::new(),
            boxes: Vec::new(),
        };
        manifest.validate().map_err(|reason| OutputError::Layout { reason })?;
        if let Some(v) = manifest.vehicles.iter().find(|v| !is_file_safe(v)) {
            return Err(OutputError::Layout {
                reason: format!("vehicle name `{v}` is not a plain identifier"),
            });
        }
        fs::create_dir_all(dir).map_err(|source| OutputError::Write { path: dir.to_path_buf(), source })?;
        for f in [MANIFEST_FILE, REPORT_FILE] {
            let p = dir.join(f);
            match fs::remove_file(&p) {
                Ok(()) => {}
                Err(e) if e.kind() == io::ErrorKind::NotFound => {}
                Err(source) => return Err(OutputError::Write { path: p, source }),
            }
        }
        Ok(ResultsWriter { dir: dir.to_path_buf(), manifest, background: None })
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Checks, before any work, that the directory's file system has room for the `planned`
    /// files (name, bytes); files of those names already there count as freed. When the free
    /// space cannot be determined, nothing is checked.
    pub fn ensure_space(&self, planned: &[(String, u64)]) -> Result<(), OutputError> {
        let existing = |f: &str| fs::metadata(self.dir.join(f)).map(|m| m.len()).unwrap_or(0);
        let need = space_needed(planned, existing);
        match fs4::available_space(&self.dir) {
            Ok(free) if free < need => Err(OutputError::NoSpace { dir: self.dir.clone(), need, free }),
            _ => Ok(()),
        }
    }

    /// The manifest so far.
    pub fn manifest(&self) -> &Manifest {
        &self.manifest
    }

    /// Saves a full tube (shape `[n_times, n_1, ..., n_d]`) as `<vehicle>.<kind>.npy`,
    /// replacing an earlier tube of the same vehicle and kind.
    pub fn write_tube(
        &mut self,
        vehicle: &str,
        kind: TubeKind,
        values: &ArrayViewD<f32>,
    ) -> Result<PathBuf, OutputError> {
        let entry = self.tube_entry(vehicle, kind, values.shape())?;
        let path = write_npy_atomic(&self.dir, &entry.file, values)?;
        self.push_tube(entry);
        Ok(path)
    }

    /// The manifest entry of a full tube of `vehicle`, after checking the vehicle and the shape.
    fn tube_entry(&self, vehicle: &str, kind: TubeKind, shape: &[usize]) -> Result<TubeEntry, OutputError> {
        self.check_vehicle(vehicle)?;
        let expected = self.manifest.tube_shape();
        check_shape(&format!("{vehicle} {}", kind.as_str()), shape, &expected)?;
        Ok(TubeEntry {
            vehicle: vehicle.into(),
            kind,
            file: format!("{vehicle}.{}.npy", kind.as_str()),
            shape: expected,
            dtype: DTYPE.into(),
            axes: (0..self.manifest.axes.len()).collect(),
        })
    }

    /// As [`ResultsWriter::write_tube`], on a background thread: the call returns once the
    /// tube is queued (it blocks while [`WRITE_QUEUE`] tubes are waiting). Errors of the write
    /// are returned by [`ResultsWriter::wait`] (or by a later call, once the writer stopped).
    pub fn write_tube_shared(
        &mut self,
        vehicle: &str,
        kind: TubeKind,
        values: Arc<ArrayD<f32>>,
    ) -> Result<(), OutputError> {
        let entry = self.tube_entry(vehicle, kind, values.shape())?;
        if self.background.is_none() {
            let (tx, rx) = std::sync::mpsc::sync_channel::<(String, Arc<ArrayD<f32>>)>(WRITE_QUEUE);
            let dir = self.dir.clone();
            let handle = std::thread::Builder::new()
                .name("islc-results".into())
                .spawn(move || {
                    for (file, values) in rx {
                        write_npy_atomic(&dir, &file, &*values)?;
                    }
                    Ok(())
                })
                .map_err(|source| OutputError::Write { path: self.dir.clone(), source })?;
            self.background = Some(Background { tx, handle });
        }
        let bg = self.background.as_ref().expect("invariant: started above");
        if bg.tx.send((entry.file.clone(), values)).is_err() {
            // The writer stopped on an error: report it.
            self.wait()?;
        }
        self.push_tube(entry);
        Ok(())
    }

    /// Waits until every tube queued by [`ResultsWriter::write_tube_shared`] is written.
    pub fn wait(&mut self) -> Result<(), OutputError> {
        let Some(Background { tx, handle }) = self.background.take() else { return Ok(()) };
        drop(tx);
        match handle.join() {
            Ok(r) => r,
            Err(_) => Err(OutputError::Write {
                path: self.dir.clone(),
                source: io::Error::other("the results writer thread panicked"),
            }),
        }
    }

    /// Saves an x–y tube (shape `[n_times, n_x, n_y]`, e.g. a danger set before broadcasting)
    /// as `<vehicle>.<kind>_xy.npy`.
    pub fn write_xy_tube(
        &mut self,
        vehicle: &str,
        kind: TubeKind,
        values: &ArrayView3<f32>,
    ) -> Result<PathBuf, OutputError> {
        self.check_vehicle(vehicle)?;
        let [nx, ny] = self.manifest.xy_shape();
        let expected = vec![self.manifest.times.len(), nx, ny];
        check_shape(&format!("{vehicle} {} (x-y)", kind.as_str()), values.shape(), &expected)?;
        let file = format!("{vehicle}.{}_xy.npy", kind.as_str());
        let path = write_npy_atomic(&self.dir, &file, values)?;
        let axes = self.manifest.position_axes.to_vec();
        self.push_tube(TubeEntry {
            vehicle: vehicle.into(),
            kind,
            file,
            shape: expected,
            dtype: DTYPE.into(),
            axes,
        });
        Ok(path)
    }

    /// Saves an x–y region (shape `[n_x, n_y]`): the road (`vehicle` `None`) or a vehicle's
    /// projected constraint.
    pub fn write_region(
        &mut self,
        vehicle: Option<&str>,
        kind: RegionKind,
        values: &ArrayView2<f32>,
    ) -> Result<PathBuf, OutputError> {
        if let Some(v) = vehicle {
            self.check_vehicle(v)?;
        }
        let expected = self.manifest.xy_shape().to_vec();
        let kind_name = match kind {
            RegionKind::Road => "road",
            RegionKind::Constraint => "constraint",
        };
        check_shape(kind_name, values.shape(), &expected)?;
        let file = match vehicle {
            Some(v) => format!("{v}.{kind_name}_xy.npy"),
            None => format!("{kind_name}_xy.npy"),
        };
        let path = write_npy_atomic(&self.dir, &file, values)?;
        self.manifest.regions.retain(|r| !(r.vehicle.as_deref() == vehicle && r.kind == kind));
        self.manifest.regions.push(RegionEntry {
            vehicle: vehicle.map(str::to_string),
            kind,
            file,
            shape: expected,
            dtype: DTYPE.into(),
        });
        Ok(path)
    }

    /// Records an entry or exit box as an x–y polygon (at least 3 vertices).
    pub fn add_box(
        &mut self,
        vehicle: &str,
        kind: BoxKind,
        polygon: Vec<[f64; 2]>,
    ) -> Result<(), OutputError> {
        self.check_vehicle(vehicle)?;
        if polygon.len() < 3 || polygon.iter().flatten().any(|c| !c.is_finite()) {
            return Err(OutputError::Layout {
                reason: format!("box polygon {polygon:?} needs 3 finite vertices"),
            });
        }
        self.manifest.boxes.retain(|b| !(b.vehicle == vehicle && b.kind == kind));
        self.manifest.boxes.push(BoxEntry { vehicle: vehicle.into(), kind, polygon });
        Ok(())
    }

    /// Writes `manifest.json`, then `report.json`, and returns the manifest.
    pub fn finish(mut self, report: &Report) -> Result<Manifest, OutputError> {
        self.wait()?;
        let mut manifest = self.manifest;
        manifest.tubes.sort_by_key(|t| (vehicle_rank(&manifest.vehicles, &t.vehicle), t.kind));
        let m = serde_json::to_string_pretty(&manifest).expect("invariant: a manifest always serializes");
        write_atomic(&self.dir, MANIFEST_FILE, |w| w.write_all(m.as_bytes()))?;
        write_atomic(&self.dir, REPORT_FILE, |w| w.write_all(report.to_json().as_bytes()))?;
        Ok(manifest)
    }

    fn check_vehicle(&self, vehicle: &str) -> Result<(), OutputError> {
        if self.manifest.vehicles.iter().any(|v| v == vehicle) {
            Ok(())
        } else {
            Err(OutputError::UnknownVehicle {
                vehicle: vehicle.into(),
                known: self.manifest.vehicles.clone(),
            })
        }
    }

    fn push_tube(&mut self, entry: TubeEntry) {
        self.manifest.tubes.retain(|t| t.file != entry.file);
        self.manifest.tubes.push(entry);
    }
}

pub(super) fn vehicle_rank(vehicles: &[String], v: &str) -> usize {
    vehicles.iter().position(|n| n == v).unwrap_or(usize::MAX)
}

pub(super) fn is_file_safe(name: &str) -> bool {
    !name.is_empty()
        && !name.starts_with('.')
        && name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
}

pub(super) fn check_shape(what: &str, found: &[usize], expected: &[usize]) -> Result<(), OutputError> {
    if found == expected {
        Ok(())
    } else {
        Err(OutputError::Shape { what: what.into(), found: found.to_vec(), expected: expected.to_vec() })
    }
}

pub(super) fn check_loaded_shape(
    path: &Path,
    found: &[usize],
    expected: &[usize],
) -> Result<(), OutputError> {
    if found == expected {
        Ok(())
    } else {
        Err(OutputError::Malformed {
            path: path.to_path_buf(),
            reason: format!("shape {found:?}, the manifest says {expected:?}"),
        })
    }
}

/// Writes `name` in `dir` through a temporary file and a rename.
pub(super) fn write_atomic(
    dir: &Path,
    name: &str,
    f: impl FnOnce(&mut BufWriter<&mut fs::File>) -> io::Result<()>,
) -> Result<PathBuf, OutputError> {
    let path = dir.join(name);
    let err = |source| OutputError::Write { path: path.clone(), source };
    let mut tmp = tempfile::Builder::new().prefix(".tmp-").tempfile_in(dir).map_err(err)?;
    {
        let mut w = BufWriter::with_capacity(1 << 20, tmp.as_file_mut());
        f(&mut w).map_err(err)?;
        w.flush().map_err(err)?;
    }
    // Temporary files are private (0600); results are for everyone who can read the directory.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        tmp.as_file().set_permissions(fs::Permissions::from_mode(0o644)).map_err(err)?;
    }
    tmp.persist(&path).map_err(|e| err(e.error))?;
    Ok(path)
}

pub(super) fn write_npy_atomic<A: WriteNpyExt>(
    dir: &Path,
    name: &str,
    array: &A,
) -> Result<PathBuf, OutputError> {
    write_atomic(dir, name, |w| array.write_npy(w).map_err(io::Error::other))
}

pub(super) fn read_npy_file<A: ReadNpyExt>(path: &Path) -> Result<A, OutputError> {
    let f = fs::File::open(path).map_err(|source| OutputError::Read { path: path.to_path_buf(), source })?;
    A::read_npy(BufReader::new(f))
        .map_err(|e| OutputError::Malformed { path: path.to_path_buf(), reason: e.to_string() })
}

pub(super) fn read_json<T: for<'de> Deserialize<'de>>(path: &Path) -> Result<T, OutputError> {
    let text =
        fs::read_to_string(path).map_err(|source| OutputError::Read { path: path.to_path_buf(), source })?;
    serde_json::from_str(&text)
        .map_err(|e| OutputError::Malformed { path: path.to_path_buf(), reason: e.to_string() })
}

/// Reads `DIR/report.json`.
pub(super) fn read_report_unguarded(dir: &Path) -> Result<Report, OutputError> {
    let path = dir.join(REPORT_FILE);
    let r: Report = read_json(&path)?;
    if r.format_version != RESULTS_FORMAT_VERSION {
        return Err(OutputError::Malformed {
            path,
            reason: format!("format version {} (this islc reads {RESULTS_FORMAT_VERSION})", r.format_version),
        });
    }
    Ok(r)
}

/// Reads and validates `DIR/manifest.json`.
pub(super) fn read_manifest_unguarded(dir: &Path) -> Result<Manifest, OutputError> {
    let path = dir.join(MANIFEST_FILE);
    let m: Manifest = read_json(&path)?;
    m.validate().map_err(|reason| OutputError::Malformed { path, reason })?;
    Ok(m)
}
