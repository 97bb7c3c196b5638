//! Memory budget of a run's output samples: estimated from the inputs
//! before anything is allocated, refused (exit 2) naming the input that makes
//! it large.

/// Largest memory a run's output samples may take (bytes): a run must fit
/// in a few hundred MB.
pub const MAX_OUTPUT_BYTES: f64 = 500e6;

/// Estimated bytes per output sample of an `n`-joint boom: the sample
/// (time, tip, joints, modal and hydraulic state, about 12 values a joint),
/// its table row and its CSV text, each about 8 bytes a value: 3 x 8 x
/// (10 + 12 n), rounded up to 64 (10 + 12 n).
pub fn bytes_per_sample(n: usize) -> f64 {
    64.0 * (10.0 + 12.0 * n as f64)
}

/// Refuse up front a simulated span `span_s` sampled at `dt` (s) whose
/// output samples would take more than [`MAX_OUTPUT_BYTES`]; `span_name` and
/// `dt_name` name the inputs (flag or boom file key) in the message.
pub fn bound_output(
    span_s: f64,
    span_name: &str,
    dt: f64,
    dt_name: &str,
    n: usize,
) -> crate::Result<()> {
    use crate::error::fmt_num;
    let samples = span_s / dt;
    let bytes = samples * bytes_per_sample(n);
    if bytes.is_nan() || bytes > MAX_OUTPUT_BYTES {
        return Err(crate::Error::Usage(format!(
            "{span_name} = {} s sampled at {dt_name} = {} s gives {} output samples, \
             about {} MB (the limit is {} MB); shorten {span_name} or enlarge {dt_name}",
            fmt_num(span_s),
            fmt_num(dt),
            fmt_num(samples.ceil()),
            fmt_num((bytes / 1e6).ceil()),
            fmt_num(MAX_OUTPUT_BYTES / 1e6)
        )));
    }
    Ok(())
}
