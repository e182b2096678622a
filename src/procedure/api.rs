//! The functions a procedure script calls (registered on its Rhai engine). The module docs
//! of [`crate::procedure`] list them for script writers.

use std::cell::RefCell;
use std::rc::Rc;

use rhai::{Dynamic, Engine, EvalAltResult, FnPtr, Map, NativeCallContext, Position};

use crate::dem::TemplateId;
use crate::lab::rig::RigParams;
use crate::math::Real;
use crate::record::LogLevel;

use super::hands;
use super::session::{Halt, Session};

type Shared = Rc<RefCell<Session>>;

/// How long `set_young` takes to change the grains' modulus by default [s]: 50 control
/// ticks, each changing it by the same factor (4.7 % a tick from 10 to 100 MPa). At once,
/// the tenfold jump of every contact's force at the same overlap throws a packing at rest
/// apart (measured on a full-rig pour of 979 Z: the kinetic energy jumped from 0.14 uJ to
/// 190 uJ and 93 % of the contacts opened); spread over 50 ms the packing follows.
const YOUNG_RAMP: Real = 0.05;
type Res<T> = Result<T, Box<EvalAltResult>>;

fn fail<T>(message: impl Into<String>) -> Res<T> {
    Err(Box::new(EvalAltResult::ErrorRuntime(
        Dynamic::from(message.into()),
        Position::NONE,
    )))
}

/// A halt of the simulation, as the script sees it: the run ends there. The runner reads
/// the reason back from [`Session::halt`].
fn halted<T>(session: &mut Session, halt: Halt) -> Res<T> {
    let message = match &halt {
        Halt::BlowUp(e) => format!("the simulation stopped: {e}"),
        Halt::Stopped => "stopped by the user".to_string(),
        Halt::OutOfTime(why) => why.clone(),
    };
    session.halt = Some(halt);
    Err(Box::new(EvalAltResult::ErrorTerminated(
        Dynamic::from(message),
        Position::NONE,
    )))
}

/// Where the call is, for the log: (file, line).
fn location(ctx: &NativeCallContext) -> (String, u32) {
    let file = ctx.call_source().unwrap_or("").to_string();
    let line = ctx.call_position().line().unwrap_or(0) as u32;
    (file, line)
}

/// Sends a line and waits for its answer; `Ok(reply)`.
fn exchange(s: &Shared, instrument: &str, line: &str) -> Res<Option<String>> {
    let mut session = s.borrow_mut();
    let id = match session.instrument(instrument) {
        Ok(id) => id,
        Err(e) => return fail(e),
    };
    match session.exchange(id, line) {
        Ok(Some(reply)) => Ok(reply),
        Ok(None) => {
            let timeout = session.timeout;
            fail(format!(
                "{instrument} did not answer `{line}` within {timeout} s of simulation time (set_timeout raises the limit)"
            ))
        }
        Err(h) => halted(&mut session, h),
    }
}

/// Reads the error queue of `instrument` until `0,"No error"`; the entries read.
fn drain_errors(s: &Shared, instrument: &str) -> Res<Vec<String>> {
    let mut errors = Vec::new();
    for _ in 0..64 {
        let reply = exchange(s, instrument, "SYST:ERR?")?.unwrap_or_default();
        if reply.starts_with("0,") || reply.is_empty() {
            break;
        }
        errors.push(reply);
    }
    Ok(errors)
}

/// A number argument that may be written as an integer (`wait(1)`).
fn number(what: &str, v: &Dynamic) -> Res<f64> {
    if let Some(x) = v.clone().try_cast::<f64>() {
        Ok(x)
    } else if let Some(x) = v.clone().try_cast::<i64>() {
        Ok(x as f64)
    } else {
        fail(format!("{what}: expected a number, not {}", v.type_name()))
    }
}

/// `plan`'s argument: seconds (at cost 1), or parts `[[seconds, cost], ...]`.
fn plan_parts(plan: &Dynamic) -> Res<Vec<(f64, f64)>> {
    let parts = match plan.clone().try_cast::<rhai::Array>() {
        None => vec![(number("plan", plan)?, 1.0)],
        Some(list) => {
            let mut parts = Vec::with_capacity(list.len());
            for (k, part) in list.iter().enumerate() {
                let pair = part
                    .clone()
                    .try_cast::<rhai::Array>()
                    .filter(|p| p.len() == 2);
                let Some(pair) = pair else {
                    return fail(format!(
                        "plan: part {k} is {part}, not [seconds, cost per simulated second]"
                    ));
                };
                parts.push((number("plan", &pair[0])?, number("plan", &pair[1])?));
            }
            parts
        }
    };
    if parts.is_empty() {
        return fail("plan([]): plan at least one part".to_string());
    }
    for (k, &(seconds, cost)) in parts.iter().enumerate() {
        if !(seconds > 0.0 && seconds.is_finite()) {
            return fail(format!(
                "plan: part {k}'s planned time is {seconds} s; it must be > 0 s"
            ));
        }
        if !(cost > 0.0 && cost.is_finite()) {
            return fail(format!("plan: part {k}'s cost is {cost}; it must be > 0"));
        }
    }
    Ok(parts)
}

fn to_json(name: &str, key: &str, v: &Dynamic) -> Res<serde_json::Value> {
    if let Some(x) = v.clone().try_cast::<i64>() {
        Ok(serde_json::Value::from(x))
    } else if let Some(x) = v.clone().try_cast::<f64>() {
        Ok(serde_json::Number::from_f64(x)
            .map(serde_json::Value::Number)
            .unwrap_or(serde_json::Value::Null))
    } else if let Some(x) = v.clone().try_cast::<bool>() {
        Ok(serde_json::Value::Bool(x))
    } else if v.is_string() {
        Ok(serde_json::Value::String(v.to_string()))
    } else {
        fail(format!(
            "mark `{name}`: `{key}` must be a number, text or bool, not {}",
            v.type_name()
        ))
    }
}

/// Registers every script function on `engine`, acting on `session`, on the rig built from
/// `rig` whose pourable shapes by keyword are `shapes` (for `place_hook`); `base` is the
/// same rig with the default grains (for `set_young`).
pub(crate) fn register(
    engine: &mut Engine,
    session: &Shared,
    rig: &RigParams,
    base: &RigParams,
    shapes: Vec<(String, TemplateId)>,
) {
    let dims = rig.clone();
    engine.register_fn("rig", move || -> Map {
        let mut map = Map::new();
        for (key, value) in [
            ("mould_diameter_mm", 2.0 * dims.mould_radius),
            ("mould_height_mm", dims.mould_height),
            ("platen_start_mm", dims.platen_start),
            ("span_mm", dims.span),
            ("d_mm", dims.d),
        ] {
            map.insert(key.into(), Dynamic::from_float(value * 1e3));
        }
        map
    });
    let mould_radius = rig.mould_radius;
    let s = session.clone();
    engine.register_fn("send", move |instrument: &str, line: &str| -> Res<()> {
        exchange(&s, instrument, line).map(|_| ())
    });
    let s = session.clone();
    engine.register_fn(
        "query",
        move |instrument: &str, line: &str| -> Res<String> {
            match exchange(&s, instrument, line)? {
                Some(reply) => Ok(reply),
                None => fail(format!(
                    "`{line}` has no query, so {instrument} sent no reply (use send)"
                )),
            }
        },
    );
    let s = session.clone();
    engine.register_fn(
        "query_num",
        move |instrument: &str, line: &str| -> Res<f64> {
            let reply = exchange(&s, instrument, line)?.unwrap_or_default();
            match reply.trim().parse::<f64>() {
                Ok(x) => Ok(x),
                Err(_) => fail(format!(
                    "{instrument} answered `{line}` with `{reply}`, not a number"
                )),
            }
        },
    );
    let s = session.clone();
    engine.register_fn("command", move |instrument: &str, line: &str| -> Res<()> {
        exchange(&s, instrument, line)?;
        let errors = drain_errors(&s, instrument)?;
        if errors.is_empty() {
            Ok(())
        } else {
            fail(format!(
                "{instrument} refused `{line}`: {}",
                errors.join("; ")
            ))
        }
    });
    let s = session.clone();
    engine.register_fn("check", move |instrument: &str| -> Res<()> {
        let errors = drain_errors(&s, instrument)?;
        if errors.is_empty() {
            Ok(())
        } else {
            fail(format!("{instrument} reported: {}", errors.join("; ")))
        }
    });
    engine.register_fn("fixed", |x: Dynamic, digits: i64| -> Res<String> {
        let x = number("fixed", &x)?;
        Ok(format!("{x:.*}", digits.clamp(0, 17) as usize))
    });
    let s = session.clone();
    engine.register_fn("now", move || -> f64 { s.borrow().bench.time() });
    let s = session.clone();
    engine.register_fn("wait", move |seconds: Dynamic| -> Res<()> {
        let seconds = number("wait", &seconds)?;
        if !(seconds >= 0.0 && seconds.is_finite()) {
            return fail(format!(
                "wait({seconds}): the time must be a number of seconds >= 0"
            ));
        }
        let mut session = s.borrow_mut();
        let t = session.bench.time() + seconds;
        match session.run_until(t) {
            Ok(()) => Ok(()),
            Err(h) => halted(&mut session, h),
        }
    });
    for with_every in [false, true] {
        let s = session.clone();
        let wait_until = move |ctx: NativeCallContext,
                               condition: FnPtr,
                               timeout: Dynamic,
                               every: Dynamic|
              -> Res<bool> {
            let timeout = number("wait_until", &timeout)?;
            let every = number("wait_until", &every)?;
            if !(timeout >= 0.0 && timeout.is_finite()) {
                return fail(format!(
                    "wait_until: the timeout must be a number of seconds >= 0, not {timeout}"
                ));
            }
            if !(every >= 0.0 && every.is_finite()) {
                return fail(format!(
                    "wait_until: the polling interval must be a number of seconds >= 0, not {every}"
                ));
            }
            let deadline = s.borrow().bench.time() + timeout;
            loop {
                // The condition may itself query the instruments: no borrow is held here.
                let met = condition.call_within_context::<bool>(&ctx, ())?;
                if met {
                    return Ok(true);
                }
                let mut session = s.borrow_mut();
                let now = session.bench.time();
                if now >= deadline {
                    return Ok(false);
                }
                let next = (now + every).min(deadline);
                let stepped = if every > 0.0 {
                    session.run_until(next)
                } else {
                    session.tick().map(|_| ())
                };
                if let Err(h) = stepped {
                    return halted(&mut session, h);
                }
            }
        };
        if with_every {
            engine.register_fn("wait_until", wait_until);
        } else {
            engine.register_fn(
                "wait_until",
                move |ctx: NativeCallContext, condition: FnPtr, timeout: Dynamic| -> Res<bool> {
                    wait_until(ctx, condition, timeout, Dynamic::from_float(0.0))
                },
            );
        }
    }
    let s = session.clone();
    engine.register_fn("telemetry", move |instrument: &str| -> Res<Dynamic> {
        let session = s.borrow();
        let id = match session.instrument(instrument) {
            Ok(id) => id,
            Err(e) => return fail(e),
        };
        let Some((seq, time, values)) = &session.observer.latest[id.0] else {
            return Ok(Dynamic::UNIT);
        };
        let mut map = Map::new();
        map.insert("seq".into(), Dynamic::from_int(*seq as i64));
        map.insert("time".into(), Dynamic::from_float(*time));
        let channels = &session
            .bench
            .device(id)
            .twin()
            .definition()
            .telemetry
            .channels;
        for (c, v) in channels.iter().zip(values) {
            if c.name != "time" {
                map.insert(c.name.as_str().into(), Dynamic::from_float(*v));
            }
        }
        Ok(Dynamic::from_map(map))
    });
    for (name, level) in [
        ("log", LogLevel::Info),
        ("warn", LogLevel::Warning),
        ("log_debug", LogLevel::Debug),
    ] {
        let s = session.clone();
        engine.register_fn(name, move |ctx: NativeCallContext, message: Dynamic| {
            let (file, line) = location(&ctx);
            s.borrow_mut().log(level, &message.to_string(), &file, line);
        });
    }
    let s = session.clone();
    engine.register_fn("stage", move |ctx: NativeCallContext, name: &str| {
        let (file, line) = location(&ctx);
        let mut session = s.borrow_mut();
        let (t, stepped) = (session.bench.time(), session.bench.stepped_time());
        session.progress.set_stage(name, t, stepped);
        session.log(LogLevel::Info, &format!("stage: {name}"), &file, line);
    });
    let s = session.clone();
    engine.register_fn("plan", move |plan: Dynamic| -> Res<()> {
        let parts = plan_parts(&plan)?;
        let mut session = s.borrow_mut();
        let stepped = session.bench.stepped_time();
        session.progress.plan(stepped, &parts);
        Ok(())
    });
    let s = session.clone();
    engine.register_fn("set_timeout", move |seconds: Dynamic| -> Res<()> {
        let seconds = number("set_timeout", &seconds)?;
        if !(seconds > 0.0 && seconds.is_finite()) {
            return fail(format!("set_timeout({seconds}): the timeout must be > 0 s"));
        }
        s.borrow_mut().timeout = seconds;
        Ok(())
    });
    let s = session.clone();
    engine.register_fn("mark", move |name: &str, values: Map| -> Res<()> {
        let mut json = serde_json::Map::new();
        for (k, v) in &values {
            json.insert(k.to_string(), to_json(name, k, v)?);
        }
        let session = s.borrow();
        if let Some(r) = &session.observer.recorder {
            r.mark(session.bench.time(), name, &json);
        }
        Ok(())
    });
    let s = session.clone();
    engine.register_fn(
        "specimen_failed",
        move |ctx: NativeCallContext, reason: &str| {
            let (file, line) = location(&ctx);
            let mut session = s.borrow_mut();
            let mut json = serde_json::Map::new();
            json.insert("status".into(), "failed".into());
            json.insert("reason".into(), reason.into());
            if let Some(r) = &session.observer.recorder {
                r.mark(session.bench.time(), "specimen", &json);
            }
            session.log(
                LogLevel::Error,
                &format!("specimen failed: {reason}"),
                &file,
                line,
            );
            if session.specimen.is_none() {
                session.specimen = Some(reason.to_string());
            }
        },
    );
    let s = session.clone();
    engine.register_fn("set_calm", move |rate: Dynamic| -> Res<()> {
        let rate = number("set_calm", &rate)?;
        if !(rate >= 0.0 && rate.is_finite()) {
            return fail(format!(
                "set_calm({rate}): the rate must be a number of 1/s >= 0"
            ));
        }
        s.borrow_mut().bench.set_calm(rate);
        Ok(())
    });
    for with_ramp in [false, true] {
        let s = session.clone();
        let base = base.clone();
        let set_young = move |mpa: Dynamic, ramp: Dynamic| -> Res<Map> {
            let mpa = number("set_young", &mpa)?;
            if !(1.0..=10000.0).contains(&mpa) {
                return fail(format!(
                    "set_young({mpa}): the modulus must be 1 to 10000 MPa"
                ));
            }
            let ramp = if with_ramp {
                number("set_young", &ramp)?
            } else {
                YOUNG_RAMP
            };
            if !(ramp >= 0.0 && ramp.is_finite()) {
                return fail(format!(
                    "set_young({mpa}, {ramp}): the ramp must be a number of seconds >= 0"
                ));
            }
            let target = base.with_young(mpa * 1e6);
            let mut session = s.borrow_mut();
            let from = session
                .bench
                .world
                .materials
                .get(crate::dem::MaterialId(0))
                .young;
            let tick = session.bench.control_dt();
            let n = ((ramp / tick).round() as usize).max(1);
            let stiffer = target.grain.young >= from;
            let (mut energy, mut peak) = (0.0, session.bench.world.kinetic_energy());
            let before = peak;
            for k in 1..=n {
                // Geometric steps, one per control tick: each stiffens every contact by the
                // same few per cent, which the packing takes up as it goes.
                let young = from * (target.grain.young / from).powf(k as Real / n as Real);
                // The step of the stiffest grain of the ramp throughout (stiffening), or of
                // the softest until the end (softening): stable all the way.
                let dt = if stiffer || k == n {
                    target.dt
                } else {
                    session.bench.world.dt()
                };
                energy += session
                    .bench
                    .set_young(young, dt)
                    .map_err(|e| format!("set_young({mpa}): {e}"))?;
                if k < n || ramp > 0.0 {
                    let t = session.bench.time() + tick;
                    if let Err(h) = session.run_until(t) {
                        return halted(&mut session, h);
                    }
                }
                peak = peak.max(session.bench.world.kinetic_energy());
            }
            let mut map = Map::new();
            map.insert("energy_uj".into(), Dynamic::from_float(energy * 1e6));
            map.insert("ke_before_uj".into(), Dynamic::from_float(before * 1e6));
            map.insert("ke_peak_uj".into(), Dynamic::from_float(peak * 1e6));
            map.insert("dt_us".into(), Dynamic::from_float(target.dt * 1e6));
            Ok(map)
        };
        if with_ramp {
            engine.register_fn("set_young", set_young);
        } else {
            engine.register_fn("set_young", move |mpa: Dynamic| {
                set_young(mpa, Dynamic::UNIT)
            });
        }
    }
    let s = session.clone();
    engine.register_fn("snapshot", move || {
        s.borrow_mut().write_snapshot();
    });
    let s = session.clone();
    engine.register_fn("turn_onto_supports", move || -> Res<Map> {
        let mut session = s.borrow_mut();
        // Particles centred beyond the clamshell's lost margin have fallen off: not turned.
        let margin = session
            .bench
            .find("clamshell")
            .and_then(|id| {
                let def = session.bench.device(id).twin().definition();
                def.settings.get("lost_margin").copied()
            })
            .unwrap_or(0.0);
        let reach = mould_radius + margin;
        let turned = match hands::turn_onto_supports(&mut session.bench.world, reach) {
            Ok(t) => t,
            Err(e) => return fail(format!("turn_onto_supports: {e}")),
        };
        let mut map = Map::new();
        map.insert("length_mm".into(), Dynamic::from_float(turned.length * 1e3));
        map.insert("top_mm".into(), Dynamic::from_float(turned.top * 1e3));
        map.insert("axis_mm".into(), Dynamic::from_float(turned.axis * 1e3));
        map.insert(
            "tilt_deg".into(),
            Dynamic::from_float(turned.tilt.to_degrees()),
        );
        Ok(map)
    });
    let s = session.clone();
    engine.register_fn("set_gravity", move |fraction: Dynamic| -> Res<()> {
        let fraction = number("set_gravity", &fraction)?;
        if !(0.0..=10.0).contains(&fraction) {
            return fail(format!(
                "set_gravity({fraction}): the fraction of the standard 9.81 m/s^2 must be 0 to 10"
            ));
        }
        s.borrow_mut().bench.set_gravity(fraction);
        Ok(())
    });
    let s = session.clone();
    let chains = shapes.clone();
    engine.register_fn("make_flexible", move || -> Res<i64> {
        let mut session = s.borrow_mut();
        let mut turned = 0;
        for (keyword, template) in &chains {
            let t = &session.bench.world.templates[template.0 as usize];
            if t.spheres.len() < 2 {
                continue;
            }
            turned += match session.bench.make_flexible(*template) {
                Ok(n) => n,
                Err(e) => return fail(format!("make_flexible: {keyword}: {e}")),
            };
        }
        Ok(turned as i64)
    });
    let s = session.clone();
    engine.register_fn(
        "place_hook",
        move |shape: &str, stiffness: Dynamic| -> Res<Map> {
            let stiffness = number("place_hook", &stiffness)?;
            let Some((_, template)) = shapes.iter().find(|(k, _)| k.eq_ignore_ascii_case(shape))
            else {
                let names: Vec<&str> = shapes.iter().map(|(k, _)| k.as_str()).collect();
                return fail(format!(
                    "place_hook: no shape `{shape}`; the shapes are {}",
                    names.join(", ")
                ));
            };
            if !(stiffness > 0.0 && stiffness.is_finite()) {
                return fail(format!(
                    "place_hook: the wire's stiffness must be > 0 N/m, not {stiffness}"
                ));
            }
            let mut session = s.borrow_mut();
            let world = &mut session.bench.world;
            let material = world.materials.find("grain").unwrap_or_default();
            let within = mould_radius;
            let hook = match hands::place_hook(world, *template, material, stiffness, within) {
                Ok(h) => h,
                Err(e) => return fail(format!("place_hook: {e}")),
            };
            let mut map = Map::new();
            map.insert("z_mm".into(), Dynamic::from_float(hook.z * 1e3));
            map.insert("bed_top_mm".into(), Dynamic::from_float(hook.bed_top * 1e3));
            // Its index among the particles (the snapshots' order), for the report.
            let particle = world.particle_of_bodies()[hook.body.0 as usize];
            map.insert("particle".into(), Dynamic::from_int(i64::from(particle)));
            Ok(map)
        },
    );
    let s = session.clone();
    engine.register_fn("count_above", move |z_mm: Dynamic| -> Res<i64> {
        let z_mm = number("count_above", &z_mm)?;
        Ok(hands::count_above(&s.borrow().bench.world, z_mm * 1e-3) as i64)
    });
    let s = session.clone();
    engine.register_fn("count_beyond", move |r_mm: Dynamic| -> Res<i64> {
        let r_mm = number("count_beyond", &r_mm)?;
        Ok(hands::count_beyond(&s.borrow().bench.world, r_mm * 1e-3) as i64)
    });
}
