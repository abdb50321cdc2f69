//! The Jaumann bound (`rheology::beyond_jaumann_bound`): where a particle's
//! stored deviatoric stress exceeds its shear modulus, `√J₂ > μ`, the
//! Jaumann-rate model is unstable. Each step counts those particles
//! (`StepReport::over_jaumann_bound`). Checked against the closed form of the
//! §4 visco-elastic compression, which stays bounded beyond the bound, the
//! build-up driven past it, whose growth rate is the one the rotation's
//! derivation gives (`rheology` module docs, "Rotation"), and the scenes that
//! stay below it.

use vepic::model::StepReport;

use crate::common::run;

/// Index of the first report satisfying `f`.
fn first(reports: &[StepReport], f: impl Fn(&StepReport) -> bool) -> Option<usize> {
    reports.iter().position(f)
}

/// Relative error of probe `k` at each report (`None` without an analytic value).
fn errors(reports: &[StepReport], k: usize) -> Vec<f64> {
    reports
        .iter()
        .map(|r| r.analytic[k].map_or(0.0, |a| (r.probes[k] - a).abs() / a.abs()))
        .collect()
}

/// The compression's sample at 32² holds 8 × 32 elements × 16 particles.
const SAMPLE_PARTICLES: usize = 4096;

/// The sample of the §4 visco-elastic compression is in uniaxial stress
/// (its free side keeps `σ_xx = 0`), so `τ_xx = −τ_zz = p` and `√J₂ = p`:
/// the closed form's pressure reaching `μ` is the bound. The bulk of the
/// sample (over half its particles) must be flagged from that step, and no
/// particle much before it.
///
/// Measured at 32², dt = 1e-3 s: μ = 1e4 MPa, all 3840 flagged particles
/// from step 405, the step whose analytic pressure first exceeds μ; μ = 8e3
/// MPa, the bulk from that step again (403), and one row of 128 particles
/// from step 395, at 0.980 of its time: a lead of 2 %, bounded at 6 %
/// (0.94).
#[test]
fn the_sample_is_flagged_where_the_closed_form_pressure_reaches_the_shear_modulus() {
    for mu in [1e4, 8e3] {
        let modulus = format!("materials.sample.shear_modulus={mu}");
        let (model, reports) = run("compression-viscoelastic.toml", &["mesh.nx=32", "mesh.nz=32", &modulus]);
        let k = model
            .probes()
            .iter()
            .position(|p| p.name == "p_sample")
            .expect("p_sample");
        let crossing = first(&reports, |r| r.analytic[k].is_some_and(|p| p > mu)).expect("the pressure reaches μ");
        let bulk = first(&reports, |r| r.over_jaumann_bound > SAMPLE_PARTICLES / 2).expect("the bulk is flagged");
        let early = first(&reports, |r| r.over_jaumann_bound > 0).expect("flagged");
        assert!(
            bulk.abs_diff(crossing) <= 1,
            "μ = {mu}: the bulk flagged at step {}, the closed form crosses at step {}",
            reports[bulk].step,
            reports[crossing].step
        );
        let lead = reports[early].time / reports[crossing].time;
        assert!(
            lead >= 0.94,
            "μ = {mu}: the first particle flagged at {lead:.4} of the crossing time"
        );
        // Each step after it stays flagged (the stress only grows).
        assert!(
            reports[bulk..]
                .iter()
                .all(|r| r.over_jaumann_bound > SAMPLE_PARTICLES / 2)
        );
    }
}

/// Beyond the bound the §4 compression stays bounded at every step: the
/// growth is at most `(√J₂/μ − 1)/dt_e`, not a factor per step, so a
/// shorter step does not make it faster. Measured at 32² to t = 0.6 s (the
/// bound is crossed at t = 0.404 s): max Vx error at I over the run 1.09e-3,
/// 2.45e-3 and 5.14e-3 at dt = 2.5e-4, 5e-4 and 1e-3 s (first order in dt:
/// before the bound it is 7.5e-4, 1.6e-3 and 3.4e-3); bounds 3× those. With
/// the previous solve's spin in the solve the same runs were 67 %, 63 % and
/// 87 % off.
#[test]
fn beyond_the_bound_the_compression_stays_bounded_at_every_step() {
    for (dt, measured) in [(2.5e-4, 1.09e-3), (5e-4, 2.45e-3), (1e-3, 5.14e-3)] {
        let (model, reports) = run(
            "compression-viscoelastic.toml",
            &["mesh.nx=32", "mesh.nz=32", "time.end=0.6", &format!("time.dt_max={dt}")],
        );
        let k = model.probes().iter().position(|p| p.name == "vx_I").expect("vx_I");
        let flagged = first(&reports, |r| r.over_jaumann_bound > 0).expect("flagged");
        let worst = errors(&reports, k).into_iter().fold(0.0f64, f64::max);
        println!(
            "dt = {dt:e}: flagged from t = {}, max Vx error {worst:.3e}",
            reports[flagged].time
        );
        assert!(
            worst <= 3.0 * measured,
            "dt = {dt:e}: Vx error {worst:.3e} (measured {measured:e})"
        );
    }
}

/// The build-up driven past the bound (ε̇ = 1 on every side, so
/// `√J₂ = τ_xx = 2ηε̇ (1 − e^{−t/α})` passes μ = 1 at t = ln 2): round-off
/// grows at the rate the rotation's derivation gives,
/// `r = (√J₂/μ − 1)/dt_e` (`rheology` module docs, "Rotation"), whatever
/// the step. The rate is fitted between the steps where the error passes
/// 1e-6 and 1e-2, `√J₂` taken at the middle of that window. Measured: 1.29
/// and 1.42 × r at dt = dt_e/2 and dt_e/4 (1 % error at t = 4.5 and 4.0);
/// bounds 0.43–2.1 (a third of the smaller, 1.5× the larger). With the
/// previous solve's spin in the solve over dt_e the rate grew as 1/dt:
/// 2.46 and 4.84 × r.
#[test]
fn beyond_the_bound_the_buildup_grows_at_the_rate_of_the_elastic_interval() {
    let gradient = "[[1.0, 0.0], [0.0, -1.0]]";
    let sides: Vec<String> = ["left", "right", "bottom", "top"]
        .iter()
        .map(|s| format!("boundary.{s}.gradient={gradient}"))
        .collect();
    let dt_e = 0.05;
    for dt in [dt_e / 2.0, dt_e / 4.0] {
        let step = format!("time.dt_max={dt}");
        let mut o: Vec<&str> = sides.iter().map(String::as_str).collect();
        o.extend(["time.end=5", &step]);
        let (_, reports) = run("stress-buildup.toml", &o);
        let e = errors(&reports, 0);
        let at = |level: f64| e.iter().position(|&x| x >= level).expect("the error grows");
        let (i0, i1) = (at(1e-6), at(1e-2));
        let (t0, t1) = (reports[i0].time, reports[i1].time);
        let rate = (e[i1] / e[i0]).ln() / (t1 - t0);
        let middle = 0.5 * (t0 + t1);
        let sqrt_j2 = 2.0 * (1.0 - (-middle).exp());
        let r = (sqrt_j2 - 1.0) / dt_e;
        println!(
            "dt = {dt}: error 1e-6 → 1e-2 over t = {t0:.4}..{t1:.4}, rate {rate:.2} = {:.3} × (√J₂/μ − 1)/dt_e",
            rate / r
        );
        assert!(
            (0.43..2.1).contains(&(rate / r)),
            "dt = {dt}: rate {rate:.2} against (√J₂/μ − 1)/dt_e = {r:.2}"
        );
    }
}

/// The shipped elastic scenes that stay at small elastic strain flag
/// nothing over their whole run (Maxwell shear, plate flexure, the
/// build-up at 1 % elastic strain, Deborah's sheared box).
#[test]
fn scenes_at_small_elastic_strain_stay_below_the_bound() {
    for scene in [
        "maxwell-shear.toml",
        "plate-flexure.toml",
        "stress-buildup.toml",
        "deborah.toml",
    ] {
        let (_, reports) = run(scene, &[]);
        let most = reports.iter().map(|r| r.over_jaumann_bound).max().unwrap_or(0);
        assert_eq!(most, 0, "{scene}: {most} particles beyond the Jaumann bound");
    }
}
