//! `vepic stability --lid-regimes`: the lid-regime map of
//! scenes/lid-regimes.toml over yield stress and shear modulus.

use std::process::Command;

use vepic::stability::{lid_grid, lid_map, lid_regime};

/// The thresholds of the regimes, as documented on `vepic::stability::LID_SCENE`.
#[test]
fn lid_regime_thresholds() {
    assert_eq!(lid_regime(0.008, 0.005, 0.012), "stagnant"); // fluctuating by 2.4×, but never moving
    assert_eq!(lid_regime(0.9, 0.8, 1.0), "mobile");
    assert_eq!(lid_regime(0.3, 0.25, 0.35), "transitional");
    assert_eq!(lid_regime(0.3, 0.05, 0.8), "episodic");
    assert_eq!(lid_regime(0.7, 0.3, 0.9), "episodic");
}

/// The `--quick` corners of the map (τ_yield ∈ {0.1, 3, 100} × μ ∈ {10, 1e4}),
/// 60 steps each: no cell blows up or fails, every cell has a mobility
/// window, and at μ = 1e4 the lid's mobility falls as its yield stress
/// rises, from a moving lid to a stagnant one. Measured mean mobilities at
/// μ = 1e4: 0.594, 0.296 and 0.0054 at τ_yield = 0.1, 3 and 100 (mobile,
/// transitional, stagnant); bounds: the weak lid above 0.2 (a third of
/// it), the strong one below 0.015 (2.8×). 6 × 60 steps in about 15 s on one
/// core; the full map's 600 steps per cell are in the README.
#[test]
fn lid_map_quick_corners_are_stable() {
    let cells = lid_map(true, 60, |_| {});
    let (cohesions, moduli) = lid_grid(true);
    assert_eq!(cells.len(), cohesions.len() * moduli.len());
    for c in &cells {
        println!(
            "τ_y = {} | μ = {} | {} | {} steps | speed ratio {:.2} | {} {:?}",
            c.cohesion, c.shear_modulus, c.status, c.steps, c.speed_ratio, c.regime, c.mobility
        );
        assert_eq!(c.status, "stable", "{c:?}");
        assert_eq!(c.steps, 60, "{c:?}");
        assert!(c.mobility.is_some(), "no mobility window: {c:?}");
    }
    let stiff = moduli.last().copied().expect("moduli");
    let mean: Vec<f64> = cohesions
        .iter()
        .map(|&y| {
            let cell = cells.iter().find(|c| c.cohesion == y && c.shear_modulus == stiff);
            cell.and_then(|c| c.mobility).expect("the cell's window").0
        })
        .collect();
    assert!(
        mean.windows(2).all(|w| w[0] > w[1]),
        "mobility against τ_yield at μ = {stiff}: {mean:?}"
    );
    assert!(mean[0] > 0.2, "the weak lid's mobility {}", mean[0]);
    assert!(
        mean[mean.len() - 1] < 0.015,
        "the strong lid's mobility {}",
        mean[mean.len() - 1]
    );
}

/// The command line writes lid-regimes.csv (one row per cell, the header
/// documented) and lid-regimes.md (a row per cohesion).
#[test]
fn lid_map_cli_writes_csv_and_markdown() {
    let out = std::env::temp_dir().join(format!("vepic-lid-map-{}", std::process::id()));
    let run = Command::new(env!("CARGO_BIN_EXE_vepic"))
        .args(["stability", "--lid-regimes", "--quick", "--steps", "2", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let csv = std::fs::read_to_string(out.join("lid-regimes.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap(),
        "cohesion,shear_modulus,status,steps,time,max_speed_over_reference,mobility_mean,mobility_min,mobility_max,regime,wall_s,message"
    );
    assert_eq!(lines.count(), 6);
    let md = std::fs::read_to_string(out.join("lid-regimes.md")).unwrap();
    assert!(md.contains("| τ_yield \\ μ | 10 | 10000 |"), "{md}");
    assert_eq!(
        md.lines()
            .filter(|l| l.starts_with("| 0.1 |") || l.starts_with("| 3 |") || l.starts_with("| 100 |"))
            .count(),
        3,
        "{md}"
    );
    // --steps belongs to the lid map only.
    let bad = Command::new(env!("CARGO_BIN_EXE_vepic"))
        .args(["stability", "--steps", "2"])
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
    std::fs::remove_dir_all(&out).ok();
}
