//! The weights' exactness and sign, and population control and sorting
//! keeping every column with its particle.

use super::*;

#[test]
fn weights_integrate_linear_functions() {
    let xi = [-0.9, -0.2, 0.4, 0.8, 0.1, -0.5];
    let eta = [-0.7, 0.6, -0.3, 0.9, 0.0, -0.1];
    let w = element_weights(&xi, &eta, 2.0);
    let s0: f64 = w.iter().sum();
    let s1: f64 = w.iter().zip(&xi).map(|(w, x)| w * x).sum();
    let s2: f64 = w.iter().zip(&eta).map(|(w, x)| w * x).sum();
    assert!((s0 - 2.0).abs() < 1e-14 && s1.abs() < 1e-14 && s2.abs() < 1e-14);
    assert!(w.iter().all(|&v| v > 0.0));
}

/// Clustered but feasible: the active set keeps the moments exact.
#[test]
fn weights_stay_exact_when_the_plain_correction_goes_negative() {
    let xi = [-0.9, -0.85, -0.8, 0.95, 0.9, -0.7];
    let eta = [-0.9, 0.9, 0.85, 0.1, -0.2, -0.8];
    let w = element_weights(&xi, &eta, 1.0);
    let s1: f64 = w.iter().zip(&xi).map(|(w, x)| w * x).sum();
    let s2: f64 = w.iter().zip(&eta).map(|(w, x)| w * x).sum();
    assert!(s1.abs() < 1e-14 && s2.abs() < 1e-14, "{s1} {s2} {w:?}");
    assert!(w.iter().all(|&v| v > 0.0));
}

#[test]
fn weights_never_negative_for_clustered_particles() {
    // Everything in one corner plus one far particle: the exact correction
    // would need a negative weight.
    let xi = [0.9, 0.95, 0.92, 0.97, -0.95];
    let eta = [0.9, 0.93, 0.97, 0.91, 0.95];
    let w = element_weights(&xi, &eta, 4.0);
    assert!(w.iter().all(|&v| v >= 0.0));
    assert!((w.iter().sum::<f64>() - 4.0).abs() < 1e-13);
}

/// The allocation-free path gives the general routine's weights: on
/// a feasible layout (its one-shot correction), and on the clustered
/// ones above where it hands over (active set, scaled-back correction)
/// and a collinear one (degenerate system).
#[test]
fn weights_in_place_match_the_general_routine() {
    let layouts: [(&[f64], &[f64]); 4] = [
        (&[-0.9, -0.2, 0.4, 0.8, 0.1, -0.5], &[-0.7, 0.6, -0.3, 0.9, 0.0, -0.1]),
        (
            &[-0.9, -0.85, -0.8, 0.95, 0.9, -0.7],
            &[-0.9, 0.9, 0.85, 0.1, -0.2, -0.8],
        ),
        (&[0.9, 0.95, 0.92, 0.97, -0.95], &[0.9, 0.93, 0.97, 0.91, 0.95]),
        (&[-0.5, 0.0, 0.5, 0.9], &[-0.5, 0.0, 0.5, 0.9]),
    ];
    for (xi, eta) in layouts {
        let general = element_weights(xi, eta, 3.0);
        let mut fast = vec![0.0; xi.len()];
        element_weights_into(xi, eta, 3.0, &mut fast);
        for (a, b) in fast.iter().zip(&general) {
            assert!((a - b).abs() < 1e-13, "{fast:?} against {general:?}");
        }
    }
}

#[test]
fn population_refills_and_thins() {
    let mesh = Mesh::uniform(4, 4, [0.0, 1.0], [0.0, 1.0], false);
    let mut s = Swarm::regular(&mesh, 16, 0.0, 1);
    // Squash all particles of the left column into element 0.
    for p in 0..s.len() {
        if s.x[p] < 0.25 {
            s.x[p] = 0.01 + 0.2 * s.x[p];
            s.z[p] = 0.01 + 0.2 * s.z[p];
        }
    }
    s.relocate(&mesh);
    let pop = Population {
        target: 16,
        min: 8,
        max: 32,
    };
    let rep = s.control_population(&mesh, pop);
    assert!(rep.added > 0 && rep.removed > 0);
    assert!(
        s.counts().all(|c| (8..=32).contains(&c)),
        "{:?}",
        s.counts().collect::<Vec<_>>()
    );
}

/// Every column travels with its particle through the sort (with
/// particles leaving the box) and population control, twice over, so the
/// second pass gathers into the buffers the first left: each particle
/// carries its number in `τ_xx` and functions of it in the other
/// columns, and its element and local coordinates are where the mesh
/// locates it.
#[test]
fn sort_and_population_control_keep_every_column_with_its_particle() {
    let mesh = Mesh::uniform(6, 4, [0.0, 1.5], [0.0, 1.0], false);
    let mut s = Swarm::regular(&mesh, 16, 0.3, 7);
    s.enable_history(true, true, true);
    // Where particle `id` is put, a scrambled place (some outside the box).
    let place = |id: usize, round: usize| {
        let t = (id * 7919 + round * 104_729) as f64;
        // crowded to the left (x ∝ u²), sparse to the right
        (1.7 * (t * 0.618_034).fract().powi(2) - 0.1, (t * 0.414_214).fract())
    };
    let tag = |s: &mut Swarm, round: usize| {
        for p in 0..s.len() {
            let id = p + 1000 * round;
            let (x, z) = place(id, round);
            s.x[p] = x;
            s.z[p] = z;
            s.material[p] = (id % 7) as u16;
            s.weight[p] = 3.0 * id as f64;
            let h = &mut s.history;
            h.tau_xx[p] = id as f64;
            for (k, c) in [&mut h.tau_xz, &mut h.spin, &mut h.pressure, &mut h.plastic_strain]
                .into_iter()
                .enumerate()
            {
                c[p] = (k + 2) as f64 * id as f64;
            }
            h.plastic_fraction[p] = -(id as f64);
        }
    };
    // Whether particle `p` is the one its tag says, with every column.
    let intact = |s: &Swarm, p: usize, round: usize| {
        let id = s.history.tau_xx[p] as usize;
        let h = &s.history;
        (s.x[p], s.z[p]) == place(id, round)
            && s.material[p] == (id % 7) as u16
            && h.tau_xz[p] == 2.0 * id as f64
            && h.spin[p] == 3.0 * id as f64
            && h.pressure[p] == 4.0 * id as f64
            && h.plastic_strain[p] == 5.0 * id as f64
            && h.plastic_fraction[p] == -(id as f64)
    };
    let located = |s: &Swarm| {
        assert_eq!(s.cell_start.last().copied(), Some(s.len()));
        for e in 0..mesh.n_elements() {
            for p in s.cell_start[e]..s.cell_start[e + 1] {
                let loc = mesh.locate(s.x[p], s.z[p]).expect("in the box");
                assert_eq!((loc.element, loc.xi, loc.eta), (e, s.xi[p], s.eta[p]), "particle {p}");
                assert_eq!(s.element[p] as usize, e, "particle {p}");
            }
        }
    };
    let pop = Population {
        target: 16,
        min: 12,
        max: 20,
    };
    for round in 0..2 {
        tag(&mut s, round);
        let outside = (0..s.len()).filter(|&p| mesh.locate(s.x[p], s.z[p]).is_none()).count();
        let before = s.len();
        let left = s.relocate(&mesh);
        assert!(outside > 0);
        assert_eq!((left, s.len()), (outside, before - outside));
        located(&s);
        assert!((0..s.len()).all(|p| intact(&s, p, round) && s.weight[p] == 3.0 * s.history.tau_xx[p]));
        let rep = s.control_population(&mesh, pop);
        assert!(rep.added > 0 && rep.removed > 0, "{rep:?}");
        located(&s);
        // The kept particles are whole; an added one copied its source's
        // columns but has its own place.
        let kept = (0..s.len()).filter(|&p| intact(&s, p, round)).count();
        assert_eq!(kept, s.len() - rep.added);
        assert_eq!(s.len(), before - outside - rep.removed + rep.added);
    }
}

/// The reference height travels with its particle through the sort, and
/// a particle added by population control takes its neighbour's
/// displacement (not its reference height).
#[test]
fn reference_height_survives_sorting_and_population_control() {
    let mesh = Mesh::uniform(4, 4, [0.0, 1.0], [0.0, 1.0], false);
    let mut s = Swarm::regular(&mesh, 16, 0.0, 1);
    assert!(!s.history.has_reference_height());
    s.enable_reference_height();
    assert_eq!(s.history.reference_z, s.z);
    // Every particle rises by more than an element: the top row leaves
    // the box, the bottom row empties (refilled); the left two columns
    // are squashed into the first, which empties the second (refilled)
    // and crowds the first (thinned).
    let dz = 0.3;
    for p in 0..s.len() {
        s.z[p] += dz;
        if s.x[p] < 0.5 {
            s.x[p] = 0.01 + 0.2 * s.x[p];
        }
    }
    // The sort moves particles between elements.
    let n = s.len();
    let left = s.relocate(&mesh);
    assert!(left > 0 && s.len() == n - left && s.history.reference_z.len() == s.len());
    let displaced = |s: &Swarm| (0..s.len()).all(|p| (s.z[p] - s.history.reference_z[p] - dz).abs() < 1e-12);
    assert!(displaced(&s), "the sort lost the reference heights");
    let pop = Population {
        target: 16,
        min: 8,
        max: 24,
    };
    let rep = s.control_population(&mesh, pop);
    assert!(rep.added > 0 && rep.removed > 0, "{rep:?}");
    assert_eq!(s.history.reference_z.len(), s.len());
    assert!(displaced(&s), "population control lost the displacement");
    // Enabling again keeps the column.
    s.enable_reference_height();
    assert!(displaced(&s));
}
