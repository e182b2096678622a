use super::*;
use rand::{RngExt, SeedableRng};

/// The vector sums of a batch are bitwise the component ones: the same windows,
/// springs and far shares, with lanes that share their lower sphere, their higher one,
/// or have it beyond the window, and short batches.
#[test]
fn batch_sums_are_bitwise_the_fields() {
    #[cfg(target_arch = "x86_64")]
    {
        if !crate::dem::lanes::unit_under_test("avx2") {
            return;
        }
        let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
        let mut r = |s: Real| rng.random_range(-s..s);
        let (s0, reach, width) = (1000, 1040, 7);
        let mut beyond = 0;
        for round in 0..500 {
            let len = 1 + round % LANES;
            let mut res = PairResult::default();
            for v in [
                &mut res.force,
                &mut res.torque_i,
                &mut res.torque_j,
                &mut res.h,
            ] {
                for c in v.iter_mut() {
                    for x in c.iter_mut() {
                        *x = r(1.0);
                    }
                }
            }
            res.force[1][0] = -0.0;
            let mut k = 0;
            let group: Vec<Touch> = (0..len)
                .map(|l| {
                    k += (r(1.0) > 0.3) as u32;
                    Touch {
                        pair: (3 * l) as u32 + (r(1.0) > 0.0) as u32,
                        sphere: k,
                    }
                })
                .collect();
            let pj: Vec<u32> = (0..3 * LANES as u32)
                .map(|_| (s0 as Real + 9.0 + r(1.0).abs() * 45.0) as u32)
                .collect();
            let acc0: Vec<PairOut> = (0..reach - s0)
                .map(|_| {
                    PairOut::new(
                        Vector::new(r(2.0), r(2.0), r(2.0)),
                        Vector::new(r(2.0), r(2.0), r(2.0)),
                    )
                })
                .collect();
            let (mut acc_a, mut acc_b, mut acc_c) = (acc0.clone(), acc0.clone(), acc0);
            let (mut hist_a, mut hist_b) = (
                vec![Vector::zeros(); pj.len()],
                vec![Vector::zeros(); pj.len()],
            );
            let (mut far_a, mut far_b) = (Vec::new(), Vec::new());
            let window = |acc, hist| Window {
                acc,
                pj: &pj,
                s0,
                reach,
                hist,
            };
            sum_batch_fields(&res, &group, window(&mut acc_a, &mut hist_a), |j, sh| {
                far_a.push((j / width, j, sh))
            });
            sum_batch(&res, &group, window(&mut acc_b, &mut hist_b), |j, sh| {
                far_b.push((j / width, j, sh))
            });
            // The AVX2 sums also where the CPU has AVX-512 (which `sum_batch` takes).
            let (mut hist_c, mut far_c) = (vec![Vector::zeros(); pj.len()], Vec::new());
            // SAFETY: the CPU has AVX2.
            let lanes_beyond =
                unsafe { sum_batch_avx2(&res, &group, &mut window(&mut acc_c, &mut hist_c)) };
            shares_beyond(&res, &group, &pj, lanes_beyond, |j, sh| {
                far_c.push((j / width, j, sh))
            });
            beyond += far_a.len();
            let bits = |v: &Vector| v.map(|x| x.to_bits());
            for (a, b) in acc_a.iter().zip(&acc_b) {
                assert_eq!(bits(&a.force), bits(&b.force), "round {round}");
                assert_eq!(bits(&a.torque), bits(&b.torque), "round {round}");
                assert_eq!(b.zero, [0.0; 2]);
            }
            for (a, b) in hist_a.iter().zip(&hist_b) {
                assert_eq!(bits(a), bits(b), "round {round}");
            }
            for (a, c) in acc_a.iter().zip(&acc_c) {
                assert_eq!(bits(&a.force), bits(&c.force), "AVX2, round {round}");
                assert_eq!(bits(&a.torque), bits(&c.torque), "AVX2, round {round}");
                assert_eq!(c.zero, [0.0; 2]);
            }
            for (a, c) in hist_a.iter().zip(&hist_c) {
                assert_eq!(bits(a), bits(c), "AVX2, round {round}");
            }
            for far in [&far_b, &far_c] {
                assert_eq!(far_a.len(), far.len());
                for (a, b) in far_a.iter().zip(far) {
                    assert_eq!((a.0, a.1), (b.0, b.1));
                    assert_eq!(bits(&a.2.force), bits(&b.2.force));
                    assert_eq!(bits(&a.2.torque), bits(&b.2.torque));
                }
            }
        }
        // Some shares went beyond the window, most into it.
        assert!(beyond > 100 && beyond < 1500, "beyond: {beyond}");
    }
}

/// 3,000 spheres (and, with `trios`, clumps of three among them) laid in layers of
/// 12 x 12 sites `gap` diameters apart (ordered in space), moving along x at random up
/// to `speed` [m/s], on a floor, with viscous damping `visc`.
fn layered(trios: bool, gap: Real, speed: Real, visc: Real) -> World {
    let mut world = World::new(crate::dem::WorldParams {
        viscous_damping: visc,
        ..Default::default()
    });
    let grain = world
        .add_material(crate::dem::Material {
            name: "grain".to_string(),
            young: 1.0e7,
            poisson: 0.3,
            density: 1000.0,
            friction: 0.5,
            restitution: 0.5,
        })
        .expect("a valid material");
    let d = 1.0e-3;
    world.add_wall(crate::dem::Wall::new(
        "floor",
        crate::dem::WallShape::Plane {
            normal: Vector::new(0.0, 0.0, 1.0),
        },
        grain,
        Vector::zeros(),
    ));
    let shape = crate::dem::Shape::sphere(d);
    let sphere = world.add_template(crate::dem::BodyTemplate::new(&shape, 1000.0));
    let a = gap * d;
    let trio: Vec<_> = (0..3)
        .map(|k| crate::dem::SphereSpec::new(Vector::new(k as Real * d, 0.0, 0.0), 0.5 * d))
        .collect();
    let trio = crate::dem::Shape::custom("trio", trio).expect("a valid clump");
    let trio = world.add_template(crate::dem::BodyTemplate::new(&trio, 1000.0));
    // Its spheres touch: at 0.99 d, the first and last of three sites overlap them.
    let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
    let mut spheres = 0;
    'fill: for layer in 0.. {
        for site in 0..144 {
            let (col, row) = (site % 12, site / 12);
            // A trio on the first three sites of every fourth row of every third layer.
            let clump = trios && layer % 3 == 1 && row % 4 == 0;
            if clump && col > 0 && col < 3 {
                continue;
            }
            if spheres >= 3000 {
                break 'fill;
            }
            let x = if clump && col == 0 {
                d
            } else {
                col as Real * a
            };
            let at = Vector::new(x, row as Real * a, (0.5 + gap * layer as Real) * d);
            let mut state = crate::dem::BodyState::at(at);
            state.velocity = Vector::new(rng.random_range(-speed..speed), 0.0, 0.0);
            let clump = clump && col == 0;
            world.add_body(if clump { trio } else { sphere }, grain, state);
            spheres += if clump { 3 } else { 1 };
        }
    }
    world
}

/// Eight vectors sorted into lanes by component and back are the vectors, component
/// by component.
#[test]
#[cfg(target_arch = "x86_64")]
fn vectors_to_lanes_and_back() {
    if !crate::dem::lanes::unit_under_test("avx512f") {
        return;
    }
    let v: Vec<Vector> = (0..8)
        .map(|l| Vector::new(l as Real, 10.0 + l as Real, 20.0 + l as Real))
        .collect();
    // SAFETY: the CPU has AVX-512F; `v` and `back` are eight Vectors, 24 f64s each.
    let (lanes, back) = unsafe {
        let lanes = vectors_to_lanes(v.as_ptr().cast());
        let mut back = vec![Vector::zeros(); 8];
        lanes_to_vectors(back.as_mut_ptr().cast(), lanes);
        let mut out = [[0.0; 8]; 3];
        for (o, x) in out.iter_mut().zip(lanes) {
            std::arch::x86_64::_mm512_storeu_pd(o.as_mut_ptr(), x);
        }
        (out, back)
    };
    for l in 0..8 {
        for e in 0..3 {
            assert_eq!(lanes[e][l], v[l][e], "lane {l}, component {e}");
        }
    }
    assert_eq!(back, v);
}

/// Plain spheres finished eight at a time ([`finish_plain8_avx512`]) step to the same
/// bits as one at a time: in a dense bed (windows reaching the chunk above) with
/// clumps among the spheres (groups that mix them go one at a time) and without, with
/// and without viscous damping, in a granular gas (shares in the far lists: blocks
/// left to the loop), on one thread and on two, by one run and by single steps; and
/// a step too long is raised for the same body.
#[test]
fn plain_spheres_in_lanes_step_to_the_same_bits() {
    // The eight lanes are AVX-512's, the four AVX2's; a CPU without them has the loop only.
    #[cfg(target_arch = "x86_64")]
    if !(crate::dem::lanes::unit_under_test("avx512f") | crate::dem::lanes::unit_under_test("avx2"))
    {
        return;
    }
    let beds = [
        (true, 0.99, 0.1, 0.0),
        (false, 0.99, 0.1, 0.0),
        (false, 0.99, 0.1, 5.0),
        (false, 1.3, 3.0, 0.0),
    ];
    for (b, &(trios, gap, speed, visc)) in beds.iter().enumerate() {
        let world = layered(trios, gap, speed, visc);
        for threads in [1, 2] {
            let stepped = |lanes: usize| {
                let mut w = world.clone();
                let mut p = Pipeline::new(threads);
                p.serial_below = 0;
                p.finish_lanes = lanes;
                p.run(&mut w, 60).expect("no blow-up");
                for _ in 0..3 {
                    p.step(&mut w).expect("no blow-up");
                }
                w
            };
            // One by one, the widest lanes the CPU has, and four (AVX2) lanes.
            let (a, b2, b3) = (stepped(0), stepped(LANES), stepped(4));
            let bits = |w: &World| {
                let v = |x: &[Vector]| x.iter().map(|v| v.map(Real::to_bits)).collect::<Vec<_>>();
                (
                    v(&w.bodies.position),
                    v(&w.bodies.velocity),
                    v(&w.bodies.angular_momentum),
                    v(&w.bodies.angular_velocity),
                    v(&w.bodies.force),
                    v(&w.bodies.torque),
                    v(&w.spheres.position),
                )
            };
            assert!(
                bits(&a) == bits(&b2) && bits(&a) == bits(&b3),
                "bed {b}, {threads} threads: bits differ"
            );
            assert_eq!(a.state_hash(), b2.state_hash());
        }
    }
    // A limit on the step below the beds' steps: the first body past it is named.
    let mut world = layered(false, 1.3, 3.0, 0.0);
    world.params.max_step_displacement = 1e-4;
    let raised = |lanes: usize| {
        let mut w = world.clone();
        let mut p = Pipeline::new(2);
        p.serial_below = 0;
        p.finish_lanes = lanes;
        format!("{:?}", p.run(&mut w, 5).expect_err("a step too long"))
    };
    assert_eq!(raised(0), raised(LANES));
    assert_eq!(raised(0), raised(4));
}

/// The ranges of a cut, as `(front, back)`.
fn cut_ranges(times: &PassTimes, n: usize, parts: usize) -> Vec<(usize, usize)> {
    times
        .cut(n, parts)
        .iter()
        .map(|r| ChunkRange::unpack(r.load(Ordering::Relaxed)))
        .collect()
}

/// A pass's report for [`PassTimes::learn`]: what each chunk took, how late the thread
/// started and when it ended.
fn pass_done(times: Vec<(usize, f64)>, lag: f64, end: f64) -> InOrderDone {
    InOrderDone {
        flags: Vec::new(),
        held: Vec::new(),
        times,
        lag,
        end,
    }
}

/// The cut of the in-order pass, as properties over random chunk times and starts: its
/// ranges follow each other and cover every chunk; each thread's expected end (its start
/// plus its chunks' times) is within one chunk's time of the others'; a thread that
/// starts later never gets more chunks; without means it is the equal cut.
#[test]
fn cuts_cover_the_chunks_and_end_together() {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
    for round in 0..400 {
        let n = rng.random_range(20..300);
        let parts = rng.random_range(2..6);
        let mut times = PassTimes {
            chunk: (0..n).map(|_| rng.random_range(0.1..3.0)).collect(),
            lag: (0..parts).map(|_| rng.random_range(0.0..2.0)).collect(),
            bias: vec![0.0; parts],
        };
        let cut = cut_ranges(&times, n, parts);
        assert_eq!(cut[0].0, 0, "round {round}");
        assert_eq!(cut[parts - 1].1, n, "round {round}");
        for w in cut.windows(2) {
            assert!(
                w[0].0 <= w[0].1 && w[0].1 == w[1].0,
                "round {round}: {cut:?}"
            );
        }
        let longest = times.chunk.iter().cloned().fold(0.0, f64::max);
        let ends: Vec<f64> = cut
            .iter()
            .zip(&times.lag)
            .map(|(&(f, b), lag)| lag + times.chunk[f..b].iter().sum::<f64>())
            .collect();
        let (lo, hi) = ends
            .iter()
            .fold((f64::MAX, f64::MIN), |(lo, hi), &e| (lo.min(e), hi.max(e)));
        assert!(hi - lo <= 2.0 * longest, "round {round}: ends {ends:?}");
        // One thread starting later: it gets no more chunks than before.
        let t = rng.random_range(0..parts);
        times.lag[t] += rng.random_range(0.0..5.0);
        let later = cut_ranges(&times, n, parts);
        let len = |r: (usize, usize)| r.1 - r.0;
        assert!(
            len(later[t]) <= len(cut[t]),
            "round {round}: {cut:?} -> {later:?}"
        );
    }
    // No means yet, or means for another number of chunks or threads: the equal cut.
    let equal = |n, parts| {
        ChunkRange::cut(n, parts)
            .iter()
            .map(|r| ChunkRange::unpack(r.load(Ordering::Relaxed)))
            .collect::<Vec<_>>()
    };
    let mut times = PassTimes::default();
    assert_eq!(cut_ranges(&times, 5, 2), equal(5, 2));
    times.chunk = vec![1.0; 4];
    times.lag = vec![0.0; 2];
    assert_eq!(cut_ranges(&times, 5, 2), equal(5, 2));
}

/// What the cut learns from the passes, as properties: the means follow the passes (a
/// steady pass time is learnt as it is); a thread that keeps ending after the others has
/// its share cut, more as it stays late, but never to nothing on a pass of many chunks,
/// and back when they end together; one pass the host made long moves the cut by no
/// more than a few chunks.
#[test]
fn cuts_learn_from_the_passes() {
    let n = 64;
    let even = |took: f64| {
        [
            pass_done((0..n / 2).map(|c| (c, took)).collect(), 0.0, 1.0),
            pass_done((n / 2..n).map(|c| (c, took)).collect(), 0.0, 1.0),
        ]
    };
    let mut times = PassTimes::default();
    for _ in 0..30 {
        times.learn(n, &even(1.0));
    }
    assert!(times.chunk.iter().all(|&c| (c - 1.0).abs() < 1e-12));
    assert_eq!(cut_ranges(&times, n, 2), [(0, 32), (32, 64)]);
    // The lower thread ends later than the upper, pass after pass: its range shrinks,
    // monotonically, and stays a good part of the pass.
    let late = |late: f64| {
        [
            pass_done((0..n / 2).map(|c| (c, 1.0)).collect(), 0.0, 1.0 + late),
            pass_done((n / 2..n).map(|c| (c, 1.0)).collect(), 0.0, 1.0),
        ]
    };
    let mut last = 32;
    for pass in 0..200 {
        times.learn(n, &late(10.0));
        let low = cut_ranges(&times, n, 2)[0].1;
        assert!(low <= last, "pass {pass}: {last} -> {low}");
        assert!(
            low >= n / 4,
            "pass {pass}: the late thread left {low} of {n}"
        );
        last = low;
    }
    assert!(last < 32, "the late thread's share was never cut");
    // Ending together again keeps the cut; ending early gives the share back.
    times.learn(n, &late(0.0));
    assert_eq!(cut_ranges(&times, n, 2)[0].1, last);
    for _ in 0..200 {
        times.learn(n, &late(-10.0));
    }
    assert!(cut_ranges(&times, n, 2)[0].1 > last);
    // One pass in which the host held a chunk up a thousand times its time.
    let mut times = PassTimes::default();
    for _ in 0..30 {
        times.learn(n, &even(1.0));
    }
    let mut held = even(1.0);
    held[0].times[3].1 = 1000.0;
    times.learn(n, &held);
    let cut = cut_ranges(&times, n, 2);
    assert!(cut[0].1.abs_diff(32) <= 3, "{cut:?}");
}

/// Parts that take the fronts of their ranges and, done, the upper halves of the
/// others' take every chunk exactly once, also when more parts than threads run at a
/// time (a part may find every range taken before it starts) and when ranges are empty.
#[test]
fn ranges_deal_every_chunk_once() {
    for (n, parts) in [(0, 2), (1, 2), (2, 3), (97, 2), (1000, 4), (5000, 9)] {
        let ranges = ChunkRange::cut(n, parts);
        let taken: Vec<AtomicUsize> = (0..n).map(|_| AtomicUsize::new(0)).collect();
        std::thread::scope(|s| {
            for part in 0..parts {
                let (ranges, taken) = (&ranges, &taken);
                s.spawn(move || {
                    while let Some(c) = ChunkRange::next(ranges, part) {
                        taken[c].fetch_add(1, Ordering::Relaxed);
                        if c % 7 == 0 {
                            // A part held up now and then, so that others take over.
                            std::thread::yield_now();
                        }
                    }
                });
            }
        });
        for (c, t) in taken.iter().enumerate() {
            assert_eq!(
                t.load(Ordering::Relaxed),
                1,
                "{n} chunks, {parts} parts: chunk {c}"
            );
        }
        for r in &ranges {
            let (f, b) = ChunkRange::unpack(r.load(Ordering::Relaxed));
            assert!(f >= b, "{n} chunks, {parts} parts: a range left");
        }
    }
}
