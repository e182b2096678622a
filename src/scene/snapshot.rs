//! Binary snapshots of a world's dynamic state: body kinematics, the forces of the current
//! state, and the contacts' tangential history. Restoring a snapshot into a world built the
//! same way (same templates, materials, walls) continues the run bit for bit.
//!
//! Layout (little endian): magic `GLSNAP01`; time, step; body count; per body the template
//! (u32), the material of its first sphere (u16), position, velocity, orientation (w, i,
//! j, k), angular momentum, force, torque (f64 each); wall count, per wall origin and
//! velocity; pair count, per pair `i`, `j` (u32) and history (3 f64); wall-history walls,
//! length and entries.

use crate::dem::{BodyState, MaterialId, TemplateId, World};
use crate::math::{Real, Rotation, Vector};

const MAGIC: &[u8; 8] = b"GLSNAP01";

/// A snapshot that cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum SnapshotError {
    /// Wrong magic or truncated data.
    #[error("snapshot: {0}")]
    Corrupt(&'static str),
    /// The snapshot does not fit the world it is restored into.
    #[error("snapshot: {0}")]
    Mismatch(String),
}

/// Serialises the dynamic state of `world`.
pub fn to_bytes(world: &World) -> Vec<u8> {
    let mut out = Vec::new();
    out.extend_from_slice(MAGIC);
    let f = |out: &mut Vec<u8>, x: Real| out.extend_from_slice(&x.to_le_bytes());
    let v = |out: &mut Vec<u8>, x: &Vector| {
        for k in 0..3 {
            out.extend_from_slice(&x[k].to_le_bytes());
        }
    };
    f(&mut out, world.time);
    out.extend_from_slice(&world.step.to_le_bytes());
    let b = &world.bodies;
    out.extend_from_slice(&(b.len() as u64).to_le_bytes());
    for i in 0..b.len() {
        out.extend_from_slice(&b.template[i].0.to_le_bytes());
        let mat = world.spheres.material[b.first_sphere[i] as usize];
        out.extend_from_slice(&mat.0.to_le_bytes());
        v(&mut out, &b.position[i]);
        v(&mut out, &b.velocity[i]);
        let q = b.orientation[i].quaternion();
        for c in [q.w, q.i, q.j, q.k] {
            f(&mut out, c);
        }
        v(&mut out, &b.angular_momentum[i]);
        v(&mut out, &b.force[i]);
        v(&mut out, &b.torque[i]);
    }
    out.extend_from_slice(&(world.walls.len() as u64).to_le_bytes());
    for w in &world.walls.walls {
        v(&mut out, &w.origin);
        v(&mut out, &w.velocity);
    }
    let (pairs, nw, wall_hist) = world.contacts.history_snapshot();
    out.extend_from_slice(&(pairs.len() as u64).to_le_bytes());
    for (i, j, h) in &pairs {
        out.extend_from_slice(&i.to_le_bytes());
        out.extend_from_slice(&j.to_le_bytes());
        v(&mut out, h);
    }
    out.extend_from_slice(&(nw as u64).to_le_bytes());
    out.extend_from_slice(&(wall_hist.len() as u64).to_le_bytes());
    for h in &wall_hist {
        v(&mut out, h);
    }
    out
}

struct Reader<'a> {
    data: &'a [u8],
}

impl Reader<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8], SnapshotError> {
        if self.data.len() < n {
            return Err(SnapshotError::Corrupt("truncated"));
        }
        let (a, b) = self.data.split_at(n);
        self.data = b;
        Ok(a)
    }
    fn u16(&mut self) -> Result<u16, SnapshotError> {
        Ok(u16::from_le_bytes(
            self.take(2)?.try_into().expect("2 bytes"),
        ))
    }
    fn u32(&mut self) -> Result<u32, SnapshotError> {
        Ok(u32::from_le_bytes(
            self.take(4)?.try_into().expect("4 bytes"),
        ))
    }
    fn u64(&mut self) -> Result<u64, SnapshotError> {
        Ok(u64::from_le_bytes(
            self.take(8)?.try_into().expect("8 bytes"),
        ))
    }
    fn f64(&mut self) -> Result<Real, SnapshotError> {
        Ok(Real::from_le_bytes(
            self.take(8)?.try_into().expect("8 bytes"),
        ))
    }
    fn vec(&mut self) -> Result<Vector, SnapshotError> {
        Ok(Vector::new(self.f64()?, self.f64()?, self.f64()?))
    }
}

/// Adds the snapshot's bodies to `world` (which must have the templates, materials and walls
/// it was taken with, and no bodies) and restores their state and contact history.
pub fn restore(world: &mut World, data: &[u8]) -> Result<(), SnapshotError> {
    let mut r = Reader { data };
    if r.take(8)? != MAGIC {
        return Err(SnapshotError::Corrupt("not a granlab snapshot"));
    }
    if !world.bodies.is_empty() {
        return Err(SnapshotError::Mismatch(
            "the world already has bodies".into(),
        ));
    }
    let time = r.f64()?;
    let step = r.u64()?;
    let n = r.u64()? as usize;
    let mut forces = Vec::with_capacity(n);
    for _ in 0..n {
        let t = r.u32()?;
        let m = r.u16()?;
        if t as usize >= world.templates.len() || m as usize >= world.materials.len() {
            return Err(SnapshotError::Mismatch(format!(
                "unknown template {t} or material {m}"
            )));
        }
        let position = r.vec()?;
        let velocity = r.vec()?;
        let (w, i, j, k) = (r.f64()?, r.f64()?, r.f64()?, r.f64()?);
        let orientation = Rotation::new_unchecked(nalgebra::Quaternion::new(w, i, j, k));
        let l = r.vec()?;
        let id = world.add_body(
            TemplateId(t),
            MaterialId(m),
            BodyState {
                position,
                orientation,
                velocity,
                angular_velocity: Vector::zeros(),
            },
        );
        let b = id.0 as usize;
        world.bodies.angular_momentum[b] = l;
        world.bodies.angular_velocity[b] = world.bodies.angular_velocity_of(b);
        forces.push((r.vec()?, r.vec()?));
    }
    let nw = r.u64()? as usize;
    if nw != world.walls.len() {
        return Err(SnapshotError::Mismatch(format!(
            "snapshot has {nw} walls, the world {}",
            world.walls.len()
        )));
    }
    for w in 0..nw {
        let (o, v) = (r.vec()?, r.vec()?);
        world.walls.walls[w].set_state(o, v);
    }
    let np = r.u64()? as usize;
    let mut pairs = Vec::with_capacity(np);
    for _ in 0..np {
        pairs.push((r.u32()?, r.u32()?, r.vec()?));
    }
    let hist_walls = r.u64()? as usize;
    let nh = r.u64()? as usize;
    let mut wall_hist = Vec::with_capacity(nh);
    for _ in 0..nh {
        wall_hist.push(r.vec()?);
    }
    // Spheres follow their bodies exactly as the drift places them.
    let ns = world.spheres.len();
    for s in 0..ns {
        let b = world.spheres.body[s] as usize;
        let arm = if world.bodies.isotropic[b] && world.bodies.sphere_count[b] == 1 {
            world.spheres.local[s]
        } else {
            crate::dem::world::arm_of(&world.bodies.orientation[b], &world.spheres.local[s])
        };
        world.spheres.arm[s] = arm;
        world.spheres.position[s] = world.bodies.position[b] + arm;
    }
    world
        .contacts
        .restore_history(ns, pairs, hist_walls, wall_hist);
    for (b, (f, t)) in forces.into_iter().enumerate() {
        world.bodies.force[b] = f;
        world.bodies.torque[b] = t;
    }
    world.time = time;
    world.step = step;
    world.mark_forces_current();
    Ok(())
}
