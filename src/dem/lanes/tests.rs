//! The lanes' tests: the selection and the fill by each vector unit against field by field.

use super::fill::*;
use super::*;
use crate::dem::kernel::{PairBatch, PairResult};
use crate::dem::material::Material;
use crate::dem::material::MaterialSet;
use rand::{RngExt, SeedableRng};

fn bits(b: &PairBatch) -> Vec<u64> {
    let mut v = Vec::new();
    let mut push = |l: &[Real; LANES]| v.extend(l.iter().map(|x| x.to_bits()));
    for a in 0..3 {
        push(&b.d[a]);
        push(&b.vi[a]);
        push(&b.vj[a]);
        push(&b.wi[a]);
        push(&b.wj[a]);
        push(&b.h[a]);
    }
    for l in [
        &b.ri,
        &b.rj,
        &b.inv_mi,
        &b.inv_mj,
        &b.normal_factor,
        &b.normal_damping,
        &b.tangential_factor,
        &b.tangential_damping,
        &b.friction,
    ] {
        push(l);
    }
    v
}

/// Whatever the CPU, [`fill_evaluate`] gives bitwise the lanes that the field-by-field
/// copy gives, and the results of evaluating them, with one material and with several
/// mixed in a batch.
#[test]
fn the_fast_fill_moves_the_same_bits() {
    let mut mats = MaterialSet::default();
    for (k, mu) in [0.5, 0.3, 0.0].into_iter().enumerate() {
        mats.add(Material {
            name: format!("m{k}"),
            young: 1e7 * (k + 1) as Real,
            poisson: 0.3,
            density: 1170.0,
            friction: mu,
            restitution: 0.5,
        })
        .expect("valid material");
    }
    let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
    let mut r = |s: Real| (rng.random::<Real>() - 0.5) * s;
    let n = 300;
    let mut geo: Vec<Geo> = Vec::new();
    let mut kin: Vec<Kin> = Vec::new();
    let mut hist = Vec::new();
    for k in 0..n {
        geo.push(Geo {
            x: Vector::new(r(1.0), r(1.0), r(1.0)),
            r: 1e-3 + r(1e-3).abs(),
        });
        let mixed = if k % 7 == 0 { (k / 7) % 3 } else { 0 };
        kin.push(Kin::new(
            Vector::new(r(2.0), r(2.0), r(2.0)),
            Vector::new(r(50.0), r(50.0), r(50.0)),
            1.0 / (1e-6 + r(1e-6).abs()),
            MaterialId(mixed as u16),
        ));
        hist.push(Vector::new(r(1e-5), r(1e-5), r(1e-5)));
    }
    let (geo, kin) = (Record::cells(&mut geo), Record::cells(&mut kin));
    let mut pick = rand_pcg::Pcg64::seed_from_u64(11);
    for batch in 0..200 {
        // Even batches: one material throughout (the broadcast path); odd: mixed.
        let mut lanes = [(0, 0, 0); LANES];
        for lane in lanes.iter_mut() {
            loop {
                *lane = (
                    pick.random_range(0..n) as u32,
                    pick.random_range(0..n) as u32,
                    pick.random_range(0..n) as u32,
                );
                let plain = |k: u32| kin[k as usize].get().material() == MaterialId(0);
                if batch % 2 == 1 || (plain(lane.0) && plain(lane.1)) {
                    break;
                }
            }
        }
        let (mut fast, mut slow) = (PairBatch::default(), PairBatch::default());
        let (mut out_fast, mut out_slow) = (PairResult::default(), PairResult::default());
        fill_evaluate(
            &mut fast,
            &lanes,
            geo,
            kin,
            &hist,
            &mats,
            5e-6,
            &mut out_fast,
        );
        fill_fields(&mut slow, &lanes, geo, kin, &hist, &mats);
        assert_eq!(bits(&fast), bits(&slow), "batch {batch}");
        // The AVX2 fill also where the CPU has AVX-512 (which `fill_evaluate` takes).
        #[cfg(target_arch = "x86_64")]
        if super::unit_under_test("avx2") {
            let mut four = PairBatch::default();
            // SAFETY: the CPU has AVX2, and the indices are in range.
            unsafe { fill_avx2(&mut four, &lanes, geo, kin, &hist, &mats) };
            assert_eq!(bits(&four), bits(&slow), "AVX2, batch {batch}");
        }
        super::super::kernel::evaluate(&slow, 5e-6, &mut out_slow);
        let res_bits = |r: &PairResult| {
            [&r.force, &r.torque_i, &r.torque_j, &r.h]
                .iter()
                .flat_map(|v| v.iter().flatten().map(|x| x.to_bits()))
                .collect::<Vec<u64>>()
        };
        assert_eq!(res_bits(&out_fast), res_bits(&out_slow), "batch {batch}");
    }
}

/// Whatever the CPU, [`select_near`] finds the touching pairs, in the same order, and
/// leaves the tags, flags and springs, that the one-by-one test gives: near lists of
/// several lengths (whole groups of eight and a remainder), pairs that touch, pairs
/// exactly at contact (not touching), a sphere with a non-finite centre (never
/// touching), pairs coming apart and coming together.
#[test]
fn the_fast_selection_finds_the_same_pairs() {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
    let n = 400;
    let s0 = 50;
    let mut geo: Vec<Geo> = (0..n)
        .map(|_| Geo {
            x: Vector::new(
                rng.random::<Real>() * 4e-3,
                rng.random::<Real>() * 4e-3,
                rng.random::<Real>() * 4e-3,
            ),
            r: 0.6e-3 + rng.random::<Real>() * 0.2e-3,
        })
        .collect();
    // Sphere 61 exactly at contact with sphere 62 (on a line, radii and distance
    // exact in binary); sphere 70 not finite.
    geo[61] = Geo {
        x: Vector::new(0.0, 0.0, 0.0),
        r: 0.5,
    };
    geo[62] = Geo {
        x: Vector::new(1.0, 0.0, 0.0),
        r: 0.5,
    };
    geo[70].x.y = Real::NAN;
    let mut kin = vec![Kin::default(); n];
    let (geo, kin) = (Record::cells(&mut geo), Record::cells(&mut kin));
    for len in [0, 5, 8, 13, 64, 1001] {
        let mut pairs = Vec::new();
        let mut own = Vec::new();
        let mut q = 0u32;
        for e in 0..len {
            let k = (e * 300 / len.max(1)) as u32;
            let j = if s0 + k as usize == 61 {
                62
            } else {
                rng.random_range(s0 + k as usize + 1..n) as u32
            };
            q += rng.random_range(1..4);
            pairs.push(Near::new(q, j, rng.random::<bool>()));
            own.push(k);
        }
        let m = q as usize + 1;
        let mut flags = vec![false; m];
        let hist = vec![Vector::new(1.0, 2.0, 3.0); m];
        for p in &pairs {
            flags[p.pair() as usize] = p.touched();
        }
        let (mut p_fast, mut p_slow) = (pairs.clone(), pairs.clone());
        let (mut f_fast, mut f_slow) = (flags.clone(), flags.clone());
        let (mut h_fast, mut h_slow) = (hist.clone(), hist.clone());
        let mut t_fast = vec![Touch::default(); len];
        let mut t_slow = vec![Touch::default(); len];
        let fast = select_near(NearSelection {
            geo,
            kin,
            s0,
            pairs: &mut p_fast,
            own: &own,
            touching: &mut t_fast,
            flags: &mut f_fast,
            hist: &mut h_fast,
        });
        let slow = select_near_fields(
            NearSelection {
                geo,
                kin,
                s0,
                pairs: &mut p_slow,
                own: &own,
                touching: &mut t_slow,
                flags: &mut f_slow,
                hist: &mut h_slow,
            },
            0,
            0,
        );
        assert_eq!(fast, slow, "{len} pairs: touching count");
        assert_eq!(t_fast[..fast], t_slow[..slow], "{len} pairs: touching");
        assert_eq!(p_fast, p_slow, "{len} pairs: tags");
        assert_eq!(f_fast, f_slow, "{len} pairs: flags");
        assert!(h_fast == h_slow, "{len} pairs: springs");
        // The AVX2 test also where the CPU has AVX-512 (which `select_near` takes).
        #[cfg(target_arch = "x86_64")]
        if super::unit_under_test("avx2") {
            let (mut p4, mut f4, mut h4) = (pairs.clone(), flags.clone(), hist.clone());
            let mut t4 = vec![Touch::default(); len];
            // SAFETY: the CPU has AVX2; `own` and `t4` are as long as the pairs.
            let four = unsafe {
                select_near_avx2(NearSelection {
                    geo,
                    kin,
                    s0,
                    pairs: &mut p4,
                    own: &own,
                    touching: &mut t4,
                    flags: &mut f4,
                    hist: &mut h4,
                })
            };
            assert_eq!(four, slow, "{len} pairs: AVX2 touching count");
            assert_eq!(t4[..four], t_slow[..slow], "{len} pairs: AVX2 touching");
            assert_eq!(p4, p_slow, "{len} pairs: AVX2 tags");
            assert_eq!(f4, f_slow, "{len} pairs: AVX2 flags");
            assert!(h4 == h_slow, "{len} pairs: AVX2 springs");
        }
        // The one-by-one test against the definition.
        let expect: Vec<Touch> = pairs
            .iter()
            .zip(&own)
            .filter(|(p, &k)| {
                let (gi, gj) = (geo[s0 + k as usize].get(), geo[p.partner as usize].get());
                let rs = gi.r + gj.r;
                (gj.x - gi.x).norm_squared() < rs * rs
            })
            .map(|(p, &k)| Touch {
                pair: p.pair(),
                sphere: k,
            })
            .collect();
        assert_eq!(t_slow[..slow], expect[..], "{len} pairs: definition");
        for (p, e) in p_slow.iter().enumerate() {
            let q = e.pair() as usize;
            let touch = expect.iter().any(|t| t.pair == e.pair());
            assert_eq!(e.touched(), touch, "{len} pairs: tag of entry {p}");
            assert_eq!(f_slow[q], touch, "{len} pairs: flag of pair {q}");
            let cleared = pairs[p].touched() && !touch;
            assert_eq!(
                h_slow[q] == Vector::zeros(),
                cleared,
                "{len} pairs: spring {q}"
            );
        }
        if len == 1001 {
            assert!(
                slow > 50 && slow < len - 50,
                "{slow} of {len} touch: too few either way"
            );
        }
    }
}
