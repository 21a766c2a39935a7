//! The Python extension of the gait lab (`gait_lab._gait_lab`): the cores of `gait analyze`,
//! `gait orientation` and `gait noise` on arrays in memory, and a recording's messages decoded
//! with the schemas in the file. Arrays come in as little-endian f64 bytes (what numpy's
//! `tobytes()` gives), results go out as the lab's JSON formats; `gait_lab` (Python) turns them
//! into DataFrames. Errors are `ValueError`s with the command line's messages.
use std::path::{Path, PathBuf};

use gait_analysis::analyze::{AnalysisOptions, analysis_file, config};
use gait_analysis::orientation::FilterArgs;
use gait_analysis::pipeline::Pipeline;
use gait_io::Arrays;
use gait_model::{AxisMap, Operator};
use gait_orientation::{Algorithm, OrientationEstimator};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

fn error(e: impl Into<anyhow::Error>) -> PyErr {
    PyValueError::new_err(format!("{:#}", e.into()))
}

/// Little-endian f64s.
fn floats(bytes: &[u8], what: &str) -> PyResult<Vec<f64>> {
    if !bytes.len().is_multiple_of(8) {
        return Err(PyValueError::new_err(format!(
            "{what}: {} bytes is not a whole number of float64 values",
            bytes.len()
        )));
    }
    Ok(bytes
        .chunks_exact(8)
        .map(|b| f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]))
        .collect())
}

/// Rows of three little-endian f64s (an n × 3 C-ordered array).
fn triples(bytes: &[u8], what: &str) -> PyResult<Vec<[f64; 3]>> {
    let v = floats(bytes, what)?;
    if !v.len().is_multiple_of(3) {
        return Err(PyValueError::new_err(format!(
            "{what}: {} values is not n × 3 (x, y, z per sample)",
            v.len()
        )));
    }
    Ok(v.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect())
}

/// The samples of one call, owned.
struct Samples {
    t: Option<Vec<f64>>,
    fs: Option<f64>,
    acc: Vec<[f64; 3]>,
    gyr: Vec<[f64; 3]>,
    mag: Option<Vec<[f64; 3]>>,
}

impl Samples {
    fn new(
        acc: &[u8],
        gyr: &[u8],
        t: Option<&[u8]>,
        fs: Option<f64>,
        mag: Option<&[u8]>,
    ) -> PyResult<Samples> {
        Ok(Samples {
            t: t.map(|t| floats(t, "t")).transpose()?,
            fs,
            acc: triples(acc, "acc")?,
            gyr: triples(gyr, "gyr")?,
            mag: mag.map(|m| triples(m, "mag")).transpose()?,
        })
    }

    fn arrays(&self) -> Arrays<'_> {
        Arrays {
            t: self.t.as_deref(),
            fs: self.fs,
            acc: &self.acc,
            gyr: &self.gyr,
            mag: self.mag.as_deref(),
        }
    }
}

fn parse_axes(axes: Option<&str>) -> PyResult<Option<AxisMap>> {
    axes.map(|a| a.parse::<AxisMap>().map_err(error))
        .transpose()
}

/// The orientation filter's options as `gait analyze` takes them.
fn filter(
    algorithm: &str,
    use_mag: bool,
    published: bool,
    fs: Option<f64>,
) -> PyResult<FilterArgs> {
    let algorithm: Algorithm = algorithm.parse().map_err(PyValueError::new_err)?;
    Ok(FilterArgs {
        algorithm,
        mag: use_mag,
        published,
        reject_acc: false,
        beta: None,
        noise_model: None,
        kp: 0.5,
        ki: 0.0,
        tau_acc: 3.0,
        tau_mag: 9.0,
        fs,
    })
}

/// `gait analyze` of arrays: the `gait-analysis/1` document as JSON.
#[pyfunction]
#[pyo3(signature = (acc, gyr, *, t=None, fs=None, mag=None, axes=None, leg_length=None,
    height=None, step_factor=None, algorithm="basic-vqf", use_mag=false, published=false))]
#[allow(clippy::too_many_arguments)]
fn analyze_json(
    py: Python<'_>,
    acc: &[u8],
    gyr: &[u8],
    t: Option<&[u8]>,
    fs: Option<f64>,
    mag: Option<&[u8]>,
    axes: Option<&str>,
    leg_length: Option<f64>,
    height: Option<f64>,
    step_factor: Option<f64>,
    algorithm: &str,
    use_mag: bool,
    published: bool,
) -> PyResult<String> {
    let samples = Samples::new(acc, gyr, t, fs, mag)?;
    let axes = parse_axes(axes)?;
    let options = AnalysisOptions {
        axes,
        device: None,
        leg_length,
        height,
        step_factor: step_factor
            .unwrap_or(gait_parameters::EstimatorParams::default().step_length_factor),
        filter: filter(algorithm, use_mag, published, fs)?,
    };
    let config = config(&options).map_err(error)?;
    py.detach(|| {
        let mut pipeline = Pipeline::new(&config);
        let read =
            gait_io::stream_arrays(&samples.arrays(), axes.as_ref(), |s| pipeline.push_input(s))?;
        let mut analysis = pipeline.finish();
        analysis.read_from(&read);
        let file = analysis_file(&analysis, Path::new(""), &config);
        Ok(serde_json::to_string(&file)?)
    })
    .map_err(|e: anyhow::Error| error(e))
}

/// `gait orientation` of arrays: (t_s, q_w, q_x, q_y, q_z) per sample, as little-endian f64
/// bytes (n × 5).
#[pyfunction]
#[pyo3(signature = (acc, gyr, *, t=None, fs=None, mag=None, axes=None, algorithm="basic-vqf",
    use_mag=false, published=false))]
#[allow(clippy::too_many_arguments)]
fn orientation_bytes(
    py: Python<'_>,
    acc: &[u8],
    gyr: &[u8],
    t: Option<&[u8]>,
    fs: Option<f64>,
    mag: Option<&[u8]>,
    axes: Option<&str>,
    algorithm: &str,
    use_mag: bool,
    published: bool,
) -> PyResult<Vec<u8>> {
    let samples = Samples::new(acc, gyr, t, fs, mag)?;
    let axes = parse_axes(axes)?;
    let config = filter(algorithm, use_mag, published, fs)?
        .config()
        .map_err(error)?;
    py.detach(|| {
        let mut core = OrientationEstimator::new(config);
        let mut estimates = Vec::new();
        gait_io::stream_arrays(&samples.arrays(), axes.as_ref(), |s| {
            core.push_into(s.imu, &mut estimates)
        })?;
        Operator::finish(&mut core, &mut estimates);
        let mut out = Vec::with_capacity(estimates.len() * 40);
        for e in &estimates {
            for v in [e.t_s, e.q.w, e.q.i, e.q.j, e.q.k] {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
        Ok(out)
    })
    .map_err(|e: anyhow::Error| error(e))
}

/// `gait noise` of one rate series (a unit at rest): the overlapping Allan deviation and the
/// noise terms, as JSON.
#[pyfunction]
#[pyo3(signature = (values, fs, *, taus="decade"))]
fn allan_json(py: Python<'_>, values: &[u8], fs: f64, taus: &str) -> PyResult<String> {
    use gait_calibration::allan;
    let values = floats(values, "values")?;
    if !(fs.is_finite() && fs > 0.0) {
        return Err(PyValueError::new_err(format!(
            "fs {fs}: a rate is a positive number of Hz"
        )));
    }
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "value {i} is not finite: an Allan deviation needs a record without holes"
        )));
    }
    let set: allan::TauSet = taus.parse().map_err(PyValueError::new_err)?;
    py.detach(|| {
        let curve = allan::oadev(&values, fs, set);
        let terms = allan::noise_terms(&curve);
        let json = serde_json::json!({
            "tau_s": curve.iter().map(|p| p.tau_s).collect::<Vec<_>>(),
            "oadev": curve.iter().map(|p| p.deviation).collect::<Vec<_>>(),
            "terms": curve.iter().map(|p| p.terms).collect::<Vec<_>>(),
            "noise_terms": terms,
        });
        Ok(json.to_string())
    })
    .map_err(|e: anyhow::Error| error(e))
}

/// Every message of a recording decoded with the schema embedded in the file: a list per topic
/// of JSON objects (the message as protobuf's JSON mapping gives it, with `log_time_ns` and
/// `publish_time_ns`), as one JSON document `{topic: [...]}`.
#[pyfunction]
fn recording_json(py: Python<'_>, path: PathBuf) -> PyResult<String> {
    py.detach(|| read_recording(&path)).map_err(error)
}

fn read_recording(path: &Path) -> anyhow::Result<String> {
    use std::collections::BTreeMap;

    use prost_reflect::{DescriptorPool, DynamicMessage, MessageDescriptor};
    let recording = gait_io::Recording::open(path)?;
    let summary = recording.summary()?;
    let mut descriptors: BTreeMap<String, MessageDescriptor> = BTreeMap::new();
    for schema in summary.schemas.values() {
        let pool = DescriptorPool::decode(schema.data.as_ref()).map_err(|e| {
            anyhow::anyhow!(
                "{}: the schema {} in the file is invalid: {e}",
                path.display(),
                schema.name
            )
        })?;
        if let Some(d) = pool.get_message_by_name(&schema.name) {
            descriptors.insert(schema.name.clone(), d);
        }
    }
    let options = prost_reflect::SerializeOptions::new()
        .stringify_64_bit_integers(false)
        .use_proto_field_name(true)
        .skip_default_fields(false);
    let mut topics: BTreeMap<String, Vec<serde_json::Value>> = BTreeMap::new();
    for m in recording.messages()? {
        let Some(descriptor) = descriptors.get(&m.schema_name) else {
            anyhow::bail!(
                "{}: topic {} has no schema {} in the file",
                path.display(),
                m.topic,
                m.schema_name
            );
        };
        let decoded = DynamicMessage::decode(descriptor.clone(), m.data.as_slice())
            .map_err(|e| anyhow::anyhow!("{}: a message of {}: {e}", path.display(), m.topic))?;
        let mut value = decoded.serialize_with_options(serde_json::value::Serializer, &options)?;
        if let serde_json::Value::Object(map) = &mut value {
            map.insert("log_time_ns".into(), m.log_time.into());
            map.insert("publish_time_ns".into(), m.publish_time.into());
            // The measurement time in Unix seconds (the JSON mapping writes a Timestamp as text).
            if let Some(stamp) = stamp_s(&decoded) {
                map.insert("stamp_s".into(), stamp.into());
            }
        }
        topics.entry(m.topic).or_default().push(value);
    }
    Ok(serde_json::to_string(&topics)?)
}

/// `header.stamp` of a decoded message, in Unix seconds.
fn stamp_s(m: &prost_reflect::DynamicMessage) -> Option<f64> {
    let header = m.get_field_by_name("header")?;
    let stamp = header.as_message()?.get_field_by_name("stamp")?;
    let stamp = stamp.as_message()?;
    let seconds = stamp.get_field_by_name("seconds")?.as_i64()?;
    let nanos = stamp.get_field_by_name("nanos")?.as_i32()?;
    Some(seconds as f64 + f64::from(nanos) * 1e-9)
}

/// `gait analyze FILE` (a recording or an IMU CSV) in memory: the `gait-analysis/1` document as
/// JSON, exactly what `gait analyze FILE --json` writes.
#[pyfunction]
#[pyo3(signature = (path, *, fs=None, axes=None, device=None, leg_length=None, height=None,
    step_factor=None, algorithm="basic-vqf", use_mag=false, published=false))]
#[allow(clippy::too_many_arguments)]
fn analyze_file_json(
    py: Python<'_>,
    path: PathBuf,
    fs: Option<f64>,
    axes: Option<&str>,
    device: Option<String>,
    leg_length: Option<f64>,
    height: Option<f64>,
    step_factor: Option<f64>,
    algorithm: &str,
    use_mag: bool,
    published: bool,
) -> PyResult<String> {
    let axes = parse_axes(axes)?;
    let options = AnalysisOptions {
        axes,
        device,
        leg_length,
        height,
        step_factor: step_factor
            .unwrap_or(gait_parameters::EstimatorParams::default().step_length_factor),
        filter: filter(algorithm, use_mag, published, fs)?,
    };
    let config = config(&options).map_err(error)?;
    py.detach(|| {
        let run = gait_analysis::analyze::Run::default();
        let analysis = gait_analysis::analyze::analyze_file_with(
            &path,
            &options.read_options(),
            &config,
            run,
        )?;
        Ok(serde_json::to_string(&analysis_file(
            &analysis, &path, &config,
        ))?)
    })
    .map_err(|e: anyhow::Error| error(e))
}

#[pymodule]
fn _gait_lab(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(analyze_json, m)?)?;
    m.add_function(wrap_pyfunction!(analyze_file_json, m)?)?;
    m.add_function(wrap_pyfunction!(orientation_bytes, m)?)?;
    m.add_function(wrap_pyfunction!(allan_json, m)?)?;
    m.add_function(wrap_pyfunction!(recording_json, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
