//! What the frame is attached to in the world: the fixtures on its crosshead.
//!
//! The crosshead carries every fixture the rig has: the compression platen (a plane with
//! normal -z), the 3-point-bending indenter (an outside cylinder along y) and the pull hook
//! (the anchor of a wire, a [`crate::dem::Tether`]). Each keeps the vertical offset from the
//! crosshead that the scene gave it at power-on, so the crosshead position reads the z of
//! the power-on fixture's reference when `crosshead_start` is that z. Only the mounted
//! fixture's wall is active; a wire has no active flag, so an unmounted hook still rides
//! with the crosshead and pulls if it is taut.

use thiserror::Error;

use crate::dem::{WallId, WallShape, World};
use crate::math::Real;

/// A fixture of the frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Fixture {
    /// The top compression platen.
    Compression,
    /// The 3-point-bending indenter.
    Bending,
    /// The pull hook on its wire.
    Hook,
}

impl Fixture {
    /// The keyword `FIXTure?` replies (`COMPRESSION`, `BENDING`, `HOOK`).
    pub fn keyword(self) -> &'static str {
        match self {
            Fixture::Compression => "COMPRESSION",
            Fixture::Bending => "BENDING",
            Fixture::Hook => "HOOK",
        }
    }

    /// The fixture named by a keyword's long form in capitals.
    pub fn from_keyword(keyword: &str) -> Option<Fixture> {
        [Fixture::Compression, Fixture::Bending, Fixture::Hook]
            .into_iter()
            .find(|f| f.keyword() == keyword)
    }

    /// Direction the crosshead moves to load a specimen with this fixture: -1 (down) for
    /// compression and bending, +1 (up) for the hook. Extension, load, strain and stress are
    /// positive when the crosshead has moved this way.
    pub fn working_sign(self) -> Real {
        match self {
            Fixture::Compression | Fixture::Bending => -1.0,
            Fixture::Hook => 1.0,
        }
    }
}

/// The frame's attachment to the world.
#[derive(Clone, Debug, PartialEq)]
pub struct FrameRig {
    /// The top compression platen: a plane with normal -z.
    pub platen: WallId,
    /// The bending indenter: an outside cylinder (radius ~8 mm) along y; the supports are
    /// fixed walls of the rig (default: none).
    pub indenter: Option<WallId>,
    /// Index into `world.tethers` of the pull hook's wire (default: none).
    pub hook: Option<usize>,
    /// Crosshead position at power-on [m]: the z of the power-on fixture's reference (the
    /// platen's plane, the indenter's lowest line, the hook's anchor).
    pub crosshead_start: Real,
    /// The fixture mounted at power-on (default: compression).
    pub fixture: Fixture,
}

impl FrameRig {
    /// A frame with only the compression platen, mounted, at `crosshead_start` [m].
    pub fn compression(platen: WallId, crosshead_start: Real) -> FrameRig {
        FrameRig {
            platen,
            indenter: None,
            hook: None,
            crosshead_start,
            fixture: Fixture::Compression,
        }
    }

    /// Whether the rig has this fixture.
    pub fn has(&self, fixture: Fixture) -> bool {
        match fixture {
            Fixture::Compression => true,
            Fixture::Bending => self.indenter.is_some(),
            Fixture::Hook => self.hook.is_some(),
        }
    }

    /// Checks the rig against the world it will act on: the walls and the wire exist and
    /// have the expected shapes, and the power-on fixture is one the rig has.
    pub fn check(&self, world: &World) -> Result<(), RigError> {
        let wall = |fixture: Fixture, id: WallId| {
            world
                .walls
                .walls
                .get(id.0 as usize)
                .ok_or(RigError::NoWall {
                    fixture,
                    wall: id.0,
                    walls: world.walls.len(),
                })
        };
        match wall(Fixture::Compression, self.platen)?.shape {
            WallShape::Plane { normal } if normal.z < -0.999_999 => {}
            _ => {
                return Err(RigError::Shape {
                    fixture: Fixture::Compression,
                    expected: "a plane with normal -z",
                })
            }
        }
        if let Some(id) = self.indenter {
            match wall(Fixture::Bending, id)?.shape {
                WallShape::Cylinder {
                    axis,
                    inside: false,
                    ..
                } if axis.z.abs() < 1e-6 => {}
                _ => {
                    return Err(RigError::Shape {
                        fixture: Fixture::Bending,
                        expected: "an outside cylinder with a horizontal axis",
                    })
                }
            }
        }
        if let Some(index) = self.hook {
            if index >= world.tethers.len() {
                return Err(RigError::NoTether {
                    index,
                    tethers: world.tethers.len(),
                });
            }
        }
        if !self.has(self.fixture) {
            return Err(RigError::NotFitted {
                fixture: self.fixture,
            });
        }
        Ok(())
    }
}

/// Why a rig does not fit its world.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum RigError {
    /// A fixture's wall id is not in the world.
    #[error("the {} fixture's wall {wall} is not in the world (it has {walls} walls)", .fixture.keyword())]
    NoWall {
        /// The fixture.
        fixture: Fixture,
        /// The wall id given.
        wall: u32,
        /// Walls in the world.
        walls: usize,
    },
    /// A fixture's wall has the wrong shape.
    #[error("the {} fixture's wall must be {expected}", .fixture.keyword())]
    Shape {
        /// The fixture.
        fixture: Fixture,
        /// What it must be.
        expected: &'static str,
    },
    /// The hook's wire is not in the world.
    #[error("the hook's wire is tether {index}, but the world has {tethers} tethers")]
    NoTether {
        /// The index given.
        index: usize,
        /// Tethers in the world.
        tethers: usize,
    },
    /// The power-on fixture is not part of the rig.
    #[error("the power-on fixture {} is not part of the rig", .fixture.keyword())]
    NotFitted {
        /// The fixture.
        fixture: Fixture,
    },
}
