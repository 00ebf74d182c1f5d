//! `swayfit simulate`, `expected` and `sensitivity`: the model without a recording.

use super::*;

/// A parameter set, a body, a record length and a protocol: what expected
/// measures are computed for.
#[derive(Debug, Args)]
pub struct ExpectedArgs {
    #[command(flatten)]
    pub params: ParamFlags,
    #[command(flatten)]
    pub subject: SubjectArgs,
    /// Record length, s.
    #[arg(long, alias = "duration", default_value_t = SimConfig::default().duration_s)]
    pub duration_s: f64,
    /// Measurement protocol.
    #[arg(long, default_value = "full-record")]
    pub protocol: ProtocolKind,
    /// Segment length, s (matched only; default the record's length).
    #[arg(long)]
    pub segment_s: Option<f64>,
    /// Optional first-order low-pass, Hz (matched only).
    #[arg(long)]
    pub lowpass_hz: Option<f64>,
}

impl ExpectedArgs {
    fn protocol(&self) -> Protocol {
        Protocol {
            segment_s: self.segment_s,
            lowpass_hz: self.lowpass_hz,
            ..Protocol::new(self.protocol)
        }
    }
}

#[derive(Debug, Args)]
pub struct SensitivityArgs {
    #[command(flatten)]
    pub point: ExpectedArgs,
    /// Parameters to differentiate, comma-separated (default every one with a positive value).
    #[arg(long, value_delimiter = ',')]
    pub parameters: Option<Vec<ParamName>>,
}

#[derive(Debug, Args)]
pub struct SimulateArgs {
    #[command(flatten)]
    pub params: ParamFlags,
    /// Duration, s.
    #[arg(long, alias = "duration", default_value_t = SimConfig::default().duration_s)]
    pub duration_s: f64,
    /// Noise seed.
    #[arg(long, default_value_t = SimConfig::default().seed)]
    pub seed: u64,
}

pub(super) fn run_simulate(a: SimulateArgs) -> Result<()> {
    let params = a.params.overrides().resolve();
    let cfg = SimConfig {
        duration_s: a.duration_s,
        seed: a.seed,
        ..SimConfig::default()
    };
    let sim = simulate(&params, &Body::default(), &cfg)?;
    let out = std::io::stdout();
    let mut w = BufWriter::new(out.lock());
    sim.write_csv(&mut w)?;
    w.flush()?;
    if let Some(t) = sim.fell_at_s {
        bail!("the model fell at t = {t:.2} s (lean beyond 15°); the trace stops there");
    }
    Ok(())
}

pub(super) fn run_expected(a: ExpectedArgs) -> Result<()> {
    let expected = expected_measures(
        &a.params.overrides().resolve(),
        &a.subject.body()?,
        &a.protocol(),
        a.duration_s,
    )?;
    print_measures(&expected, None, None)
}

pub(super) fn run_sensitivity(a: SensitivityArgs) -> Result<()> {
    let s = sensitivity_at(
        &a.point.params.overrides().resolve(),
        &a.point.subject.body()?,
        &a.point.protocol(),
        a.point.duration_s,
        a.parameters.as_deref(),
    )?;
    print_json(&s)
}
