//! The linear mixed model of group effects (docs/group.md): per trial i of
//! subject j in condition c, y_ijc = x_ijcᵀβ + u_j + w_jc + e_ijc with
//! u_j ~ N(0, σ_b²) (the between-subject spread), w_jc ~ N(0, σ_c²) (how
//! the effects differ between people: a subject × condition cell) and
//! e_ijc ~ N(0, σ_w² + v_ijc), v the trial's own within-trial variance
//! (known, from its Fisher interval) and σ_w² the within-subject repeat
//! variance beyond it (estimated, not assumed). The variances by restricted
//! maximum likelihood (REML), β by generalised least squares at them. A
//! subject's covariance is diagonal plus two nested constants, so its
//! inverse and determinant are closed-form (Sherman–Morrison twice).

use crate::fit::{NelderMead, NmSettings, spd_inverse};
use statrs::distribution::{ContinuousCDF, StudentsT};

/// One trial of the model: its subject (an index), design row (with the
/// intercept's 1 first), response and known variance.
#[derive(Debug, Clone, PartialEq)]
pub struct MixedRow {
    pub subject: usize,
    pub x: Vec<f64>,
    pub y: f64,
    pub known_var: f64,
}

/// The model fitted.
#[derive(Debug, Clone, PartialEq)]
pub struct MixedFit {
    pub beta: Vec<f64>,
    /// Covariance of β̂ at the REML variances.
    pub cov_beta: Vec<Vec<f64>>,
    /// Between-subject SD.
    pub between_sd: f64,
    /// SD between a subject's conditions beyond the effects (how much the
    /// effects differ between people).
    pub cell_sd: f64,
    /// Repeat SD within a subject's condition, beyond the trials' own
    /// estimation variance.
    pub within_sd: f64,
    pub n_subjects: usize,
    pub n_trials: usize,
    /// Subject × condition cells.
    pub n_cells: usize,
    /// Mean of the trials' known variances.
    pub mean_known_var: f64,
    /// Whether column k of the design is constant within every subject (a
    /// between-subject covariate: its degrees of freedom are the subjects').
    pub between_column: Vec<bool>,
}

/// Smallest SD the search considers (σ at 0 is a boundary REML may reach).
const MIN_SD: f64 = 1e-6;

/// The variances of the model: between subjects, between a subject's
/// conditions (subject × condition cells), and between repeats.
#[derive(Debug, Clone, Copy)]
struct Variances {
    subject: f64,
    cell: f64,
    repeat: f64,
}

/// Σ over subjects of the GLS pieces at the variances: XᵀV⁻¹X, XᵀV⁻¹y,
/// yᵀV⁻¹y and ln|V|.
struct Pieces {
    xtvx: Vec<Vec<f64>>,
    xtvy: Vec<f64>,
    ytvy: f64,
    log_det: f64,
}

/// One subject's inner products under V⁻¹, V = A + σ_s² 11ᵀ with A block
/// diagonal over the subject's cells, each D_c + σ_c² 11ᵀ (D the repeat
/// plus known variances): Sherman–Morrison twice.
struct SubjectMetric<'a> {
    /// The subject's rows, by cell.
    cells: Vec<Vec<&'a MixedRow>>,
    /// Per cell: the weights 1/d and c_c = σ_c²/(1 + σ_c² Σ 1/d).
    weights: Vec<(Vec<f64>, f64)>,
    /// σ_s²/(1 + σ_s² ⟨1, 1⟩_A).
    subject_c: f64,
    log_det: f64,
}

impl<'a> SubjectMetric<'a> {
    fn new(cells: Vec<Vec<&'a MixedRow>>, v: Variances) -> Self {
        let mut log_det = 0.0;
        let weights: Vec<(Vec<f64>, f64)> = cells
            .iter()
            .map(|rows| {
                let w: Vec<f64> = rows
                    .iter()
                    .map(|r| 1.0 / (v.repeat + r.known_var))
                    .collect();
                let sum: f64 = w.iter().sum();
                log_det += rows
                    .iter()
                    .map(|r| (v.repeat + r.known_var).ln())
                    .sum::<f64>()
                    + (1.0 + v.cell * sum).ln();
                (w, v.cell / (1.0 + v.cell * sum))
            })
            .collect();
        let mut m = SubjectMetric {
            cells,
            weights,
            subject_c: 0.0,
            log_det,
        };
        let ones = m.a_inner(&|_| 1.0, &|_| 1.0);
        m.subject_c = v.subject / (1.0 + v.subject * ones);
        m.log_det += (1.0 + v.subject * ones).ln();
        m
    }

    /// ⟨a, b⟩ under A⁻¹.
    fn a_inner(&self, a: &dyn Fn(&MixedRow) -> f64, b: &dyn Fn(&MixedRow) -> f64) -> f64 {
        self.cells
            .iter()
            .zip(&self.weights)
            .map(|(rows, (w, c))| {
                let (mut ab, mut sa, mut sb) = (0.0, 0.0, 0.0);
                for (r, wi) in rows.iter().zip(w) {
                    ab += wi * a(r) * b(r);
                    sa += wi * a(r);
                    sb += wi * b(r);
                }
                ab - c * sa * sb
            })
            .sum()
    }

    /// ⟨a, b⟩ under V⁻¹.
    fn inner(&self, a: &dyn Fn(&MixedRow) -> f64, b: &dyn Fn(&MixedRow) -> f64) -> f64 {
        let one = |_: &MixedRow| 1.0;
        self.a_inner(a, b) - self.subject_c * self.a_inner(a, &one) * self.a_inner(&one, b)
    }
}

fn pieces(subjects: &[Vec<Vec<&MixedRow>>], p: usize, v: Variances) -> Pieces {
    let mut out = Pieces {
        xtvx: vec![vec![0.0; p]; p],
        xtvy: vec![0.0; p],
        ytvy: 0.0,
        log_det: 0.0,
    };
    for cells in subjects {
        let m = SubjectMetric::new(cells.clone(), v);
        out.log_det += m.log_det;
        let y = |r: &MixedRow| r.y;
        for a in 0..p {
            let xa = move |r: &MixedRow| r.x[a];
            for b in a..p {
                let xb = move |r: &MixedRow| r.x[b];
                let v = m.inner(&xa, &xb);
                out.xtvx[a][b] += v;
                if a != b {
                    out.xtvx[b][a] += v;
                }
            }
            out.xtvy[a] += m.inner(&xa, &y);
        }
        out.ytvy += m.inner(&y, &y);
    }
    out
}

/// β̂ and its covariance from the pieces (none when XᵀV⁻¹X is singular).
fn gls(pc: &Pieces) -> Option<(Vec<f64>, Vec<Vec<f64>>)> {
    let cov = spd_inverse(&pc.xtvx)?;
    let beta = cov
        .iter()
        .map(|row| row.iter().zip(&pc.xtvy).map(|(a, b)| a * b).sum())
        .collect();
    Some((beta, cov))
}

/// The variances at ln σ_subject, ln σ_cell, ln σ_repeat.
fn variances(theta: &[f64]) -> Variances {
    let var = |t: f64| t.exp().max(MIN_SD).powi(2);
    Variances {
        subject: var(theta[0]),
        cell: var(theta[1]),
        repeat: var(theta[2]),
    }
}

/// −2 × the REML log-likelihood (up to a constant) at ln σ_b, ln σ_w.
fn neg2_reml(subjects: &[Vec<Vec<&MixedRow>>], p: usize, theta: &[f64]) -> f64 {
    let pc = pieces(subjects, p, variances(theta));
    let Some((beta, cov)) = gls(&pc) else {
        return f64::INFINITY;
    };
    // rᵀV⁻¹r = yᵀV⁻¹y − β̂ᵀXᵀV⁻¹y; ln|XᵀV⁻¹X| = −ln|cov|.
    let quad = pc.ytvy - beta.iter().zip(&pc.xtvy).map(|(a, b)| a * b).sum::<f64>();
    let log_det_info = -log_det_spd(&cov).unwrap_or(f64::NAN);
    let v = pc.log_det + log_det_info + quad;
    if v.is_finite() { v } else { f64::INFINITY }
}

/// ln det of a symmetric positive-definite matrix (Cholesky).
fn log_det_spd(a: &[Vec<f64>]) -> Option<f64> {
    let n = a.len();
    let mut l = vec![vec![0.0; n]; n];
    let mut sum = 0.0;
    for i in 0..n {
        for j in 0..=i {
            let s: f64 = a[i][j] - (0..j).map(|k| l[i][k] * l[j][k]).sum::<f64>();
            if i == j {
                if s.is_nan() || s <= 0.0 {
                    return None;
                }
                l[i][i] = s.sqrt();
                sum += 2.0 * s.sqrt().ln();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    Some(sum)
}

/// The mixed model fitted to `rows` (design rows of one length, the
/// intercept first); none when the design does not determine β.
pub fn fit_mixed(rows: &[MixedRow]) -> Option<MixedFit> {
    let p = rows.first()?.x.len();
    let n_subjects = rows.iter().map(|r| r.subject).max()? + 1;
    let mut groups: Vec<Vec<&MixedRow>> = vec![Vec::new(); n_subjects];
    for r in rows {
        groups[r.subject].push(r);
    }
    groups.retain(|g| !g.is_empty());
    // A subject's cells: its trials of one design row (one condition).
    let subjects: Vec<Vec<Vec<&MixedRow>>> = groups
        .iter()
        .map(|g| {
            let mut cells: Vec<Vec<&MixedRow>> = Vec::new();
            for r in g {
                match cells.iter_mut().find(|c| c[0].x == r.x) {
                    Some(c) => c.push(r),
                    None => cells.push(vec![r]),
                }
            }
            cells
        })
        .collect();
    // A start from the data's spread: each component a third of it.
    let mean = rows.iter().map(|r| r.y).sum::<f64>() / rows.len() as f64;
    let spread = (rows.iter().map(|r| (r.y - mean).powi(2)).sum::<f64>() / rows.len() as f64)
        .sqrt()
        .max(1e-3);
    let start = [(spread / 3.0).ln(); 3];
    let nm = NelderMead {
        settings: NmSettings {
            tol_fun: 1e-9,
            tol_x: 1e-7,
            max_iterations: 3000,
            max_evaluations: 6000,
        },
    };
    let out = nm.minimize_restarted(
        &start,
        |x| NelderMead::log_simplex(x, 0.5),
        2,
        |t| Some(neg2_reml(&subjects, p, t)),
        |_, _, _| {},
    );
    let v = variances(&out.x);
    let pc = pieces(&subjects, p, v);
    let (beta, cov_beta) = gls(&pc)?;
    let between_column = (0..p)
        .map(|k| {
            groups
                .iter()
                .all(|g| g.iter().all(|r| (r.x[k] - g[0].x[k]).abs() < 1e-12))
        })
        .collect();
    Some(MixedFit {
        beta,
        cov_beta,
        between_sd: v.subject.sqrt(),
        cell_sd: v.cell.sqrt(),
        within_sd: v.repeat.sqrt(),
        n_subjects: groups.len(),
        n_trials: rows.len(),
        n_cells: subjects.iter().map(Vec::len).sum(),
        mean_known_var: rows.iter().map(|r| r.known_var).sum::<f64>() / rows.len() as f64,
        between_column,
    })
}

impl MixedFit {
    /// Degrees of freedom of coefficient k's t interval. A column constant
    /// within subjects: the subjects less the between-subject columns. A
    /// within-subject column's effect is known from two variances — how
    /// the people's responses differ (σ_c², on the subject × condition
    /// cells' df) and the repeats' (σ_w² + v̄ per cell's r̄ trials, on the
    /// trials' df) — so its df is their Satterthwaite combination: the
    /// cells' when people differ, the trials' when they do not.
    pub fn df(&self, k: usize) -> f64 {
        let between = self.between_column.iter().filter(|b| **b).count();
        let within = self.between_column.len() - between;
        if self.between_column[k] {
            return (self.n_subjects as f64 - between as f64).max(1.0);
        }
        let df_cells = (self.n_cells as f64 - self.n_subjects as f64 - within as f64).max(1.0);
        let df_trials = (self.n_trials as f64 - self.n_cells as f64).max(1.0);
        let per_cell = self.n_trials as f64 / self.n_cells.max(1) as f64;
        let cells = self.cell_sd.powi(2);
        let repeats = (self.within_sd.powi(2) + self.mean_known_var) / per_cell;
        let df =
            (cells + repeats).powi(2) / (cells.powi(2) / df_cells + repeats.powi(2) / df_trials);
        if df.is_finite() {
            df.clamp(df_cells, df_cells + df_trials)
        } else {
            df_cells
        }
    }

    /// The 95 % interval of coefficient k: β̂_k ± t₀.₉₇₅(df)·SE.
    pub fn interval_95(&self, k: usize) -> (f64, f64) {
        let t =
            StudentsT::new(0.0, 1.0, self.df(k)).map_or(crate::fit::Z_95, |t| t.inverse_cdf(0.975));
        let half = t * self.cov_beta[k][k].max(0.0).sqrt();
        (self.beta[k] - half, self.beta[k] + half)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two subjects, two trials each, one within-subject column.
    fn rows(y: [f64; 4], v: f64) -> Vec<MixedRow> {
        [(0, 0.0), (0, 1.0), (1, 0.0), (1, 1.0)]
            .iter()
            .zip(y)
            .map(|(&(subject, c), y)| MixedRow {
                subject,
                x: vec![1.0, c],
                y,
                known_var: v,
            })
            .collect()
    }

    #[test]
    fn a_balanced_within_subject_effect_is_the_mean_of_the_subjects_differences() {
        // Subject offsets cancel in a balanced within-subject contrast.
        let f = fit_mixed(&rows([1.0, 1.3, 2.0, 2.1], 0.01)).unwrap();
        assert!((f.beta[1] - 0.2).abs() < 1e-6, "{:?}", f.beta);
        assert!((f.beta[0] - 1.5).abs() < 1e-6, "{:?}", f.beta);
        assert!(f.between_sd > 0.5, "subjects 1 apart: {}", f.between_sd);
        assert_eq!(f.between_column, vec![true, false]);
        assert!(f.df(1) >= 1.0 && f.df(1) <= 2.0, "{}", f.df(1));
    }

    #[test]
    fn the_gls_estimate_is_the_weighted_mean_without_subject_spread() {
        // One trial per subject, no within column: β₀ is the mean weighted
        // by 1/(σ_b² + σ_w² + v), here equal weights.
        let r: Vec<MixedRow> = [0.0, 1.0, 2.0, 3.0]
            .iter()
            .enumerate()
            .map(|(s, &y)| MixedRow {
                subject: s,
                x: vec![1.0],
                y,
                known_var: 0.04,
            })
            .collect();
        let f = fit_mixed(&r).unwrap();
        assert!((f.beta[0] - 1.5).abs() < 1e-9);
        // REML: the variances and v add up to the sample variance 5/3.
        let total = f.between_sd.powi(2) + f.cell_sd.powi(2) + f.within_sd.powi(2) + 0.04;
        assert!((total - 5.0 / 3.0).abs() < 1e-4, "{total}");
        assert!((f.cov_beta[0][0] - total / 4.0).abs() < 1e-4);
    }
}
