//! The Jaumann bound (`rheology::beyond_jaumann_bound`): where a particle's
//! stored deviatoric stress exceeds its shear modulus, `√J₂ > μ`, the
//! Jaumann-rate model is unstable. Each step counts those particles
//! (`StepReport::over_jaumann_bound`). Checked against the closed form of the
//! §4 visco-elastic compression, where the error grows once it is crossed,
//! and on the scenes that stay below it.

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

/// Beyond the bound the model is unstable: at a step a quarter of the
/// default (2.5e-4 s, 2000 steps to t = 0.5 s) the growth has steps enough
/// to show. Measured at 32²: Vx at I within 7.5e-4 of the closed form up to
/// the first flagged step (t = 0.404 s), then 67 % (above 1 % from
/// t = 0.471 s). Bounds: 3 × 7.5e-4 before, at least 20 % after.
#[test]
fn beyond_the_bound_the_error_grows_and_not_before() {
    let (model, reports) = run(
        "compression-viscoelastic.toml",
        &["mesh.nx=32", "mesh.nz=32", "time.dt_max=2.5e-4"],
    );
    let k = model.probes().iter().position(|p| p.name == "vx_I").expect("vx_I");
    let flagged = first(&reports, |r| r.over_jaumann_bound > 0).expect("flagged");
    let e = errors(&reports, k);
    let before = e[..flagged].iter().fold(0.0f64, |a, &b| a.max(b));
    let after = e[flagged..].iter().fold(0.0f64, |a, &b| a.max(b));
    assert!(
        before <= 2.3e-3,
        "Vx error {before:.3e} before the bound (t < {})",
        reports[flagged].time
    );
    assert!(after >= 0.2, "Vx error {after:.3e} beyond the bound: no growth");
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
