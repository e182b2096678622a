//! The CSV outputs of a scene run, written under one folder.
//!
//! Each file starts with a header whose column names carry their SI unit after the last
//! `_` group (`t_s`, `floor_fz_N`, `vx_m_s` for m/s, `tx_N_m` for N m; quaternion
//! components and counts have none). Numbers are written in Rust's shortest round-trip form,
//! so a value read back is bit for bit the value computed.
//!
//! - `walls.csv`: `t_s,step`, then per wall `NAME_x_m, NAME_y_m, NAME_z_m` (origin),
//!   `NAME_fx_N, NAME_fy_N, NAME_fz_N` (force of the particles on the wall),
//!   `NAME_tx_N_m, NAME_ty_N_m, NAME_tz_N_m` (torque about the origin), `NAME_contacts`,
//!   `NAME_work_J` (work done by the wall on the particles so far);
//! - `particles.csv`, one row per chosen body per sample: `t_s,step,body,x_m,y_m,z_m,
//!   vx_m_s,vy_m_s,vz_m_s,wx_rad_s,wy_rad_s,wz_rad_s,fx_N,fy_N,fz_N,qw,qx,qy,qz` (centre of
//!   mass, velocity, angular velocity, total force including gravity, orientation);
//! - `energy.csv`: `t_s,step,kinetic_J,translational_J,rotational_J,potential_J,
//!   wall_work_J` (potential energy of gravity, zero at the origin);
//! - `contacts.csv`: `t_s,step,bodies,pair_contacts,wall_contacts,listed_pairs,
//!   max_overlap_ratio,rebuilds` (overlap as a fraction of the smaller radius);
//! - `final.csv`, once at the end: `body,shape,material,x_m,y_m,z_m,qw,qx,qy,qz,vx_m_s,
//!   vy_m_s,vz_m_s,wx_rad_s,wy_rad_s,wz_rad_s`;
//! - `scene.toml`: a copy of the scene file, so the folder says how it was made.
//!
//! Files are buffered and flushed at least every second of wall time, at the end, and when a
//! run stops early, so a run that blows up (or is interrupted) keeps its data.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::dem::{EngineStats, WallId, World};
use crate::math::{Real, Vector};

use super::build::{ParticlePlan, Scene};
use super::run::Sink;

/// How often buffered rows reach the disk.
const FLUSH_EVERY: Duration = Duration::from_secs(1);

/// One CSV file.
struct Csv {
    out: BufWriter<File>,
    line: String,
}

impl Csv {
    fn create(path: &Path, header: &[String]) -> std::io::Result<Csv> {
        let mut out = BufWriter::new(File::create(path)?);
        writeln!(out, "{}", header.join(","))?;
        Ok(Csv {
            out,
            line: String::new(),
        })
    }

    fn num(&mut self, x: Real) -> &mut Self {
        if !self.line.is_empty() {
            self.line.push(',');
        }
        self.line.push_str(&number(x));
        self
    }

    fn int(&mut self, x: u64) -> &mut Self {
        if !self.line.is_empty() {
            self.line.push(',');
        }
        self.line.push_str(&x.to_string());
        self
    }

    fn text(&mut self, s: &str) -> &mut Self {
        if !self.line.is_empty() {
            self.line.push(',');
        }
        self.line.push_str(s);
        self
    }

    fn vector(&mut self, v: &Vector) -> &mut Self {
        self.num(v.x).num(v.y).num(v.z)
    }

    fn end(&mut self) -> std::io::Result<()> {
        self.line.push('\n');
        self.out.write_all(self.line.as_bytes())?;
        self.line.clear();
        Ok(())
    }
}

/// A number in its shortest round-trip form: plain for ordinary magnitudes, with an exponent
/// for very small or large ones (Rust's `{}` would write 1e-300 with 300 zeros).
pub fn number(x: Real) -> String {
    let a = x.abs();
    if x == 0.0 || (1e-4..1e7).contains(&a) || !x.is_finite() {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// The CSV writers of one run.
pub struct CsvOutputs {
    walls: Option<(Csv, Vec<WallId>)>,
    particles: Option<(Csv, ParticlePlan)>,
    energy: Option<Csv>,
    contacts: Option<Csv>,
    final_path: Option<PathBuf>,
    files: Vec<PathBuf>,
    last_flush: Instant,
}

impl CsvOutputs {
    /// Creates `dir` (and its parents), the files the scene's output plan asks for with
    /// their headers, and the copy of the scene file.
    pub fn create(dir: &Path, scene: &Scene) -> std::io::Result<CsvOutputs> {
        std::fs::create_dir_all(dir)?;
        let plan = &scene.output;
        let mut files = Vec::new();
        let copy = dir.join("scene.toml");
        std::fs::write(&copy, &scene.text)?;
        files.push(copy);
        let mut open = |name: &str, header: Vec<String>| -> std::io::Result<Csv> {
            let path = dir.join(name);
            let csv = Csv::create(&path, &header)?;
            files.push(path);
            Ok(csv)
        };
        let head = |cols: &[&str]| -> Vec<String> { cols.iter().map(|c| c.to_string()).collect() };
        let walls = if plan.walls.is_empty() {
            None
        } else {
            let mut header = head(&["t_s", "step"]);
            for id in &plan.walls {
                let n = &scene.world.walls.get(*id).name;
                for col in [
                    "x_m", "y_m", "z_m", "fx_N", "fy_N", "fz_N", "tx_N_m", "ty_N_m", "tz_N_m",
                    "contacts", "work_J",
                ] {
                    header.push(format!("{n}_{col}"));
                }
            }
            Some((open("walls.csv", header)?, plan.walls.clone()))
        };
        let particles = match &plan.particles {
            ParticlePlan::None => None,
            p => {
                let header = head(&[
                    "t_s", "step", "body", "x_m", "y_m", "z_m", "vx_m_s", "vy_m_s", "vz_m_s",
                    "wx_rad_s", "wy_rad_s", "wz_rad_s", "fx_N", "fy_N", "fz_N", "qw", "qx", "qy",
                    "qz",
                ]);
                Some((open("particles.csv", header)?, p.clone()))
            }
        };
        let energy = if plan.energy {
            let cols = [
                "t_s",
                "step",
                "kinetic_J",
                "translational_J",
                "rotational_J",
                "potential_J",
                "wall_work_J",
            ];
            Some(open("energy.csv", head(&cols))?)
        } else {
            None
        };
        let contacts = if plan.contacts {
            let cols = [
                "t_s",
                "step",
                "bodies",
                "pair_contacts",
                "wall_contacts",
                "listed_pairs",
                "max_overlap_ratio",
                "rebuilds",
            ];
            Some(open("contacts.csv", head(&cols))?)
        } else {
            None
        };
        let final_path = plan.final_state.then(|| dir.join("final.csv"));
        if let Some(p) = &final_path {
            files.push(p.clone());
        }
        Ok(CsvOutputs {
            walls,
            particles,
            energy,
            contacts,
            final_path,
            files,
            last_flush: Instant::now(),
        })
    }

    /// The files written (or to be written at the end), in a fixed order.
    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }

    fn flush_all(&mut self) -> std::io::Result<()> {
        if let Some((c, _)) = &mut self.walls {
            c.out.flush()?;
        }
        if let Some((c, _)) = &mut self.particles {
            c.out.flush()?;
        }
        for c in [&mut self.energy, &mut self.contacts].into_iter().flatten() {
            c.out.flush()?;
        }
        self.last_flush = Instant::now();
        Ok(())
    }
}

impl Sink for CsvOutputs {
    fn sample(&mut self, world: &World, stats: &EngineStats) -> std::io::Result<()> {
        let (t, step) = (world.time, world.step);
        if let Some((c, ids)) = &mut self.walls {
            c.num(t).int(step);
            for id in ids.iter() {
                let w = world.walls.get(*id);
                c.vector(&w.origin)
                    .vector(&w.force)
                    .vector(&w.torque)
                    .int(w.contacts as u64)
                    .num(w.work);
            }
            c.end()?;
        }
        if let Some((c, plan)) = &mut self.particles {
            let b = &world.bodies;
            let row = |c: &mut Csv, i: usize| -> std::io::Result<()> {
                let q = b.orientation[i].quaternion();
                c.num(t).int(step).int(i as u64);
                c.vector(&b.position[i])
                    .vector(&b.velocity[i])
                    .vector(&b.angular_velocity[i])
                    .vector(&b.force[i]);
                c.num(q.w).num(q.i).num(q.j).num(q.k);
                c.end()
            };
            match plan {
                ParticlePlan::None => {}
                ParticlePlan::All => {
                    for i in 0..b.len() {
                        row(c, i)?;
                    }
                }
                ParticlePlan::Ids(ids) => {
                    for id in ids {
                        if (id.0 as usize) < b.len() {
                            row(c, id.0 as usize)?;
                        }
                    }
                }
            }
        }
        if let Some(c) = &mut self.energy {
            let b = &world.bodies;
            let (mut trans, mut rot) = (0.0, 0.0);
            for i in 0..b.len() {
                trans += 0.5 * b.mass[i] * b.velocity[i].norm_squared();
                rot += 0.5 * b.angular_momentum[i].dot(&b.angular_velocity[i]);
            }
            let work: Real = world.walls.walls.iter().map(|w| w.work).sum();
            c.num(t)
                .int(step)
                .num(trans + rot)
                .num(trans)
                .num(rot)
                .num(world.potential_energy())
                .num(work);
            c.end()?;
        }
        if let Some(c) = &mut self.contacts {
            let k = &world.contacts;
            c.num(t)
                .int(step)
                .int(world.bodies.len() as u64)
                .int(k.touching)
                .int(k.wall_touching);
            c.int(k.listed_pairs() as u64)
                .num(stats.max_overlap)
                .int(stats.rebuilds);
            c.end()?;
        }
        if self.last_flush.elapsed() >= FLUSH_EVERY {
            self.flush_all()?;
        }
        Ok(())
    }

    fn finish(&mut self, world: &World) -> std::io::Result<()> {
        if let Some(path) = &self.final_path {
            let header: Vec<String> = [
                "body", "shape", "material", "x_m", "y_m", "z_m", "qw", "qx", "qy", "qz", "vx_m_s",
                "vy_m_s", "vz_m_s", "wx_rad_s", "wy_rad_s", "wz_rad_s",
            ]
            .iter()
            .map(|c| c.to_string())
            .collect();
            let mut c = Csv::create(path, &header)?;
            let b = &world.bodies;
            for i in 0..b.len() {
                let shape = &world.templates[b.template[i].0 as usize].name;
                let material = &world
                    .materials
                    .get(world.spheres.material[b.first_sphere[i] as usize])
                    .name;
                let q = b.orientation[i].quaternion();
                c.int(i as u64)
                    .text(shape)
                    .text(material)
                    .vector(&b.position[i]);
                c.num(q.w)
                    .num(q.i)
                    .num(q.j)
                    .num(q.k)
                    .vector(&b.velocity[i])
                    .vector(&b.angular_velocity[i]);
                c.end()?;
            }
            c.out.flush()?;
        }
        self.flush_all()
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.flush_all()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_round_trip_and_stay_short() {
        for x in [
            0.0,
            1.0,
            -2.5,
            1e-3,
            0.1 + 0.2,
            1.2345e-7,
            -3e12,
            6.02e23,
            1e-300,
            123456.789,
        ] {
            let s = number(x);
            assert_eq!(s.parse::<Real>().unwrap(), x, "{s}");
            assert!(s.len() <= 24, "{s}");
        }
        assert_eq!(number(1e-300), "1e-300");
        assert_eq!(number(0.05), "0.05");
    }
}
