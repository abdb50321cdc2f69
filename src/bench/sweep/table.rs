//! The benchmark scenes of the sweep: for each, the shipped scene, the probe
//! its error is measured on, how that error is normalised, the base point and
//! the swept parameters.

/// How the error of a run is normalised.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Norm {
    /// `max_t |v − a| / |a|` over the run: for a probe whose analytic value
    /// stays away from zero (Vx at I in the compression tests).
    Pointwise,
    /// `max_t |v − a| / max_t |a|`: for an analytic value that starts at zero
    /// (stress build-up, Maxwell shear loading from rest), where the pointwise
    /// ratio would be dominated by the first steps.
    Peak,
    /// `|v − a| / |a|` at the last step: for a steady state the run relaxes
    /// towards (plate flexure), whose transient the analytic value is not.
    Final,
}

/// One swept parameter of a scene: its values (quick, full) and the overrides
/// that set one value on top of the scene's base point.
pub struct Sweep {
    pub label: &'static str,
    pub quick: &'static [f64],
    pub full: &'static [f64],
    pub set: fn(f64) -> Vec<String>,
}

/// A benchmark scene: a shipped scene, the probe its error is measured on,
/// the base point (overrides, including the model end time) and its sweeps.
pub struct BenchScene {
    pub name: &'static str,
    pub text: &'static str,
    pub probe: &'static str,
    pub norm: Norm,
    /// Overrides of the base point, for quick and full runs.
    pub base: fn(bool) -> Vec<String>,
    pub sweeps: Vec<Sweep>,
}

impl BenchScene {
    /// The overrides of every run of this scene: base point, then the swept value.
    pub fn cases(&self, quick: bool) -> Vec<CaseSpec> {
        let mut cases = Vec::new();
        for (k, sw) in self.sweeps.iter().enumerate() {
            for &v in if quick { sw.quick } else { sw.full } {
                let mut o = (self.base)(quick);
                o.extend((sw.set)(v));
                cases.push(CaseSpec {
                    scene: self.name,
                    sweep: k,
                    value: v,
                    overrides: o,
                });
            }
        }
        cases
    }
}

/// One run of the sweep.
#[derive(Clone, Debug)]
pub struct CaseSpec {
    pub scene: &'static str,
    /// Index into the scene's sweeps.
    pub sweep: usize,
    pub value: f64,
    pub overrides: Vec<String>,
}

fn res(n: f64) -> Vec<String> {
    vec![format!("mesh.nx={n}"), format!("mesh.nz={n}")]
}
fn ppc(n: f64) -> Vec<String> {
    vec![format!("particles.per_cell={n}")]
}
fn dt_max(v: f64) -> Vec<String> {
    vec![format!("time.dt_max={v:e}")]
}
fn dt_e(v: f64) -> Vec<String> {
    vec![format!("elasticity.dt_e={v:e}")]
}

/// The compression scenes share their sweeps: resolution (quick 16–64,
/// full to 128 or 256), particles per cell at the base resolution, and the
/// step cap (the paper's dt = 1e-3 s is the base).
fn compression(name: &'static str, text: &'static str, top: f64, elastic: bool) -> BenchScene {
    let mut sweeps = vec![
        Sweep {
            label: "resolution",
            quick: &[16.0, 32.0, 64.0],
            full: if top >= 256.0 {
                &[16.0, 32.0, 64.0, 128.0, 256.0]
            } else {
                &[16.0, 32.0, 64.0, 128.0]
            },
            set: res,
        },
        Sweep {
            label: "particles per cell",
            quick: &[4.0, 9.0, 16.0, 25.0],
            full: &[4.0, 9.0, 16.0, 36.0],
            set: ppc,
        },
        Sweep {
            label: "dt",
            quick: &[4e-3, 2e-3, 1e-3, 5e-4],
            full: &[4e-3, 2e-3, 1e-3, 5e-4, 2.5e-4],
            set: dt_max,
        },
    ];
    if elastic {
        // α = η/μ = 100 s: dt_e from the step itself up to a tenth of α.
        sweeps.push(Sweep {
            label: "dt_e",
            quick: &[1e-3, 1e-2, 1e-1, 1.0, 10.0],
            full: &[1e-3, 1e-2, 1e-1, 1.0, 10.0],
            set: dt_e,
        });
    }
    BenchScene {
        name,
        text,
        probe: "vx_I",
        norm: Norm::Pointwise,
        // Quick: the first fifth of the squeeze (100 steps of dt = 1e-3 s) at
        // 32²; full: the whole run to H = h0/2 at 64², the tests' set-up.
        base: |quick| {
            if quick {
                vec!["mesh.nx=32".into(), "mesh.nz=32".into(), "time.end=0.1".into()]
            } else {
                vec!["mesh.nx=64".into(), "mesh.nz=64".into(), "time.end=0.5".into()]
            }
        },
        sweeps,
    }
}

/// The benchmark scenes, one entry each.
pub fn scenes() -> Vec<BenchScene> {
    vec![
        BenchScene {
            name: "blankenbach-1a",
            text: include_str!("../../../scenes/blankenbach-1a.toml"),
            probe: "nu",
            // The run stops at its steady state (Nu and Vrms changing by less
            // than 1e-5 per step over 20 steps): the error is the last step's
            // against Blankenbach's Nu = 4.884409, the time the time to steady state.
            norm: Norm::Final,
            base: |quick| {
                if quick {
                    vec!["mesh.nx=32".into(), "mesh.nz=32".into()]
                } else {
                    vec![]
                }
            },
            sweeps: vec![
                Sweep {
                    label: "resolution",
                    quick: &[16.0, 32.0],
                    full: &[16.0, 32.0, 64.0, 128.0],
                    set: res,
                },
                // The explicit energy step: dt ≤ d h²/κ (stable below 0.5).
                Sweep {
                    label: "diffusion number",
                    quick: &[0.25, 0.5],
                    full: &[0.125, 0.25, 0.5],
                    set: |d| vec![format!("temperature.diffusion_number={d}")],
                },
            ],
        },
        BenchScene {
            name: "plate-flexure",
            text: include_str!("../../../scenes/plate-flexure.toml"),
            probe: "w_load",
            norm: Norm::Final,
            // Steady by t ≈ 3 at dt = 0.2; quick: to t = 3 on a coarser mesh.
            base: |quick| {
                if quick {
                    vec!["mesh.nx=80".into(), "mesh.nz=14".into(), "time.end=3.0".into()]
                } else {
                    vec!["time.end=6.0".into()]
                }
            },
            sweeps: vec![
                Sweep {
                    label: "resolution (elements through the plate)",
                    quick: &[4.0, 6.0],
                    full: &[2.0, 4.0, 6.0, 8.0, 12.0],
                    // nz = 3.5 k (the box is 3.5 plate thicknesses high),
                    // nx = 20 k: elements 0.2/k high, 1.5 times as wide.
                    set: |k| vec![format!("mesh.nz={}", 3.5 * k), format!("mesh.nx={}", 20.0 * k)],
                },
                Sweep {
                    label: "dt (= dt_e)",
                    quick: &[0.2, 1.0],
                    full: &[0.1, 0.2, 0.5, 1.0, 2.0],
                    set: |v| vec![format!("time.dt_max={v:e}"), format!("elasticity.dt_e={v:e}")],
                },
            ],
        },
        compression(
            "compression-viscous",
            include_str!("../../../scenes/compression-viscous.toml"),
            256.0,
            false,
        ),
        compression(
            "compression-compressible",
            include_str!("../../../scenes/compression-compressible.toml"),
            128.0,
            false,
        ),
        compression(
            "compression-viscoelastic",
            include_str!("../../../scenes/compression-viscoelastic.toml"),
            128.0,
            true,
        ),
        BenchScene {
            name: "maxwell-shear",
            text: include_str!("../../../scenes/maxwell-shear.toml"),
            probe: "tau_xz",
            norm: Norm::Peak,
            // Underworld2's set-up (20 particles per cell, dt_e/α = 0.1,
            // dt = dt_e/3) at 16², so the external reference compares like
            // with like; the whole run (load to t = 1, relax to t = 2).
            base: |_| {
                vec![
                    "mesh.nx=16".into(),
                    "mesh.nz=16".into(),
                    "particles.per_cell=20".into(),
                    "elasticity.dt_e=0.1".into(),
                    // Written as the dt_e sweep writes dt_e/3, so the base
                    // point is the same case in every sweep.
                    format!("time.dt_max={:e}", 0.1 / 3.0),
                    "time.end=2.0".into(),
                ]
            },
            sweeps: vec![
                Sweep {
                    label: "resolution",
                    quick: &[16.0, 32.0, 64.0],
                    full: &[16.0, 32.0, 64.0],
                    set: res,
                },
                // The layer is homogeneous, so particles per cell only cost
                // time; the sweeps that move its error are the steps.
                Sweep {
                    label: "dt_e (dt = dt_e/3)",
                    quick: &[0.8, 0.4, 0.2, 0.1, 0.05],
                    full: &[0.8, 0.4, 0.2, 0.1, 0.05, 0.025],
                    set: |v| vec![format!("elasticity.dt_e={v:e}"), format!("time.dt_max={:e}", v / 3.0)],
                },
                Sweep {
                    label: "dt_e first order",
                    quick: &[0.4, 0.2, 0.1, 0.05],
                    full: &[0.4, 0.2, 0.1, 0.05, 0.025],
                    set: |v| {
                        vec![
                            "elasticity.scheme=\"first_order\"".into(),
                            format!("elasticity.dt_e={v:e}"),
                            format!("time.dt_max={:e}", v / 3.0),
                        ]
                    },
                },
            ],
        },
        BenchScene {
            name: "stress-buildup",
            text: include_str!("../../../scenes/stress-buildup.toml"),
            probe: "tau_xx",
            norm: Norm::Peak,
            base: |_| vec!["time.end=3.0".into()],
            sweeps: vec![
                Sweep {
                    label: "resolution",
                    quick: &[4.0, 8.0, 16.0],
                    full: &[4.0, 8.0, 16.0, 32.0],
                    set: res,
                },
                // The exponential scheme is exact for a constant strain rate
                // (round-off at every dt_e); the first-order one shows the
                // trade-off.
                Sweep {
                    label: "dt_e",
                    quick: &[0.2, 0.1, 0.05],
                    full: &[0.4, 0.2, 0.1, 0.05, 0.025],
                    set: dt_e,
                },
                Sweep {
                    label: "dt_e first order",
                    quick: &[0.2, 0.1, 0.05, 0.025],
                    full: &[0.4, 0.2, 0.1, 0.05, 0.025, 0.0125],
                    set: |v| {
                        vec![
                            "elasticity.scheme=\"first_order\"".into(),
                            format!("elasticity.dt_e={v:e}"),
                        ]
                    },
                },
            ],
        },
        BenchScene {
            name: "stress-relaxation",
            text: include_str!("../../../scenes/stress-relaxation.toml"),
            probe: "tau_xx",
            // τ₀ e^{−t/α} never reaches zero: pointwise, as the tests measure it.
            norm: Norm::Pointwise,
            base: |_| vec![],
            sweeps: vec![Sweep {
                label: "dt_e first order, no smoothing",
                quick: &[2000.0, 1000.0, 500.0, 250.0],
                full: &[2000.0, 1000.0, 500.0, 250.0, 125.0],
                set: |v| {
                    vec![
                        "elasticity.scheme=\"first_order\"".into(),
                        "elasticity.smoothing=false".into(),
                        format!("elasticity.dt_e={v:e}"),
                    ]
                },
            }],
        },
    ]
}
