//! The physics core: rigid multi-sphere bodies, Hertz-Mindlin contacts, walls, the
//! integrator and the step pipeline. No tokio, no I/O, no MCAP: a world steps in a plain loop.
//!
//! - [`shape`]: particle shapes (Z family, rod, sphere, user lists);
//! - [`mass`]: exact mass properties of sphere unions, and body templates;
//! - [`material`], [`restitution`], [`contact`]: materials, pair coefficients and the
//!   contact law;
//! - [`kernel`]: the sphere-pair law for a batch of pairs, in SIMD lanes;
//! - [`contact_list`]: the touching contacts of a world at one instant, with their forces;
//! - [`wall`]: planes, disks, cylinders and mould halves with prescribed motion;
//! - [`bodies`]: the bodies and spheres as struct-of-arrays, and their indices;
//! - [`world`]: the state (bodies, spheres, walls, contacts, clock);
//! - [`flex`]: flexible particles, beads held in their shape by bonds that bend;
//! - [`neighbor`]: cell grid and Verlet list with tangential history;
//! - [`pipeline`]: one step (velocity Verlet + symplectic rotation), in parallel,
//!   deterministic;
//! - [`timestep`]: Rayleigh time and analytic Hertz impact;
//! - [`pour`]: random packings, settling, packing fraction;
//! - [`rest`]: a world in static equilibrium skips its steps until something comes near;
//! - [`error`]: how a blow-up is reported.

pub mod bodies;
pub mod contact;
pub mod contact_list;
pub mod error;
pub mod flex;
pub(crate) mod kernel;
pub(crate) mod lanes;
pub mod mass;
pub mod material;
pub mod neighbor;
pub mod pipeline;
pub mod pour;
pub mod rest;
pub mod restitution;
pub mod shape;
pub mod tether;
pub mod timestep;
pub mod wall;
pub mod world;

pub use contact_list::{contact_list, ContactInfo, ContactPartner};
pub use error::BlowUp;
pub use flex::{FlexError, FlexSet};
pub use mass::BodyTemplate;
pub use material::{Material, MaterialId, MaterialSet, PairCoeffs};
pub use pipeline::{EngineStats, PhaseTimes, Pipeline};
pub use pour::{pour, settle, CylinderRegion, PourParams, SettleParams};
pub use rest::{RestParams, RestWatch};
pub use shape::{Shape, SphereSpec};
pub use tether::Tether;
pub use wall::{Wall, WallId, WallMotion, WallShape};
pub use world::{BodyId, BodyState, ParticleRef, SphereId, TemplateId, World, WorldParams};

#[cfg(test)]
mod tests {
    use std::collections::{BTreeMap, BTreeSet};
    use std::path::Path;

    /// The modules of `dem/` a module's code (not its comments, not its tests) names, as
    /// `super::m` or `crate::dem::m`; a folder's files count as its module.
    fn imports() -> BTreeMap<String, BTreeSet<String>> {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("src/dem");
        let mut files = Vec::new();
        let mut dirs = vec![root.clone()];
        while let Some(d) = dirs.pop() {
            for e in std::fs::read_dir(&d).unwrap() {
                let p = e.unwrap().path();
                if p.is_dir() {
                    dirs.push(p);
                } else if p.extension().is_some_and(|x| x == "rs") {
                    files.push(p);
                }
            }
        }
        let module_names: BTreeSet<String> = files
            .iter()
            .map(|p| {
                let rel = p.strip_prefix(&root).unwrap();
                let first = rel
                    .components()
                    .next()
                    .unwrap()
                    .as_os_str()
                    .to_string_lossy();
                first.trim_end_matches(".rs").to_string()
            })
            .filter(|m| m != "mod")
            .collect();
        let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
        for p in &files {
            let rel = p.strip_prefix(&root).unwrap();
            let name = rel
                .components()
                .next()
                .unwrap()
                .as_os_str()
                .to_string_lossy();
            let name = name.trim_end_matches(".rs").to_string();
            if name == "mod" || rel.ends_with("tests.rs") {
                continue;
            }
            let text = std::fs::read_to_string(p).unwrap();
            let code = text.split("#[cfg(test)]\nmod tests").next().unwrap();
            let deps = graph.entry(name.clone()).or_default();
            for line in code.lines() {
                let line = line.split("//").next().unwrap();
                for prefix in ["super::", "crate::dem::"] {
                    for (at, _) in line.match_indices(prefix) {
                        let m: String = line[at + prefix.len()..]
                            .chars()
                            .take_while(|c| c.is_ascii_lowercase() || *c == '_')
                            .collect();
                        if m != name && module_names.contains(&m) {
                            deps.insert(m);
                        }
                    }
                }
            }
        }
        graph
    }

    /// No two modules of `dem/` import each other, directly or round a longer circle (the
    /// layering ARCHITECTURE.md describes). Fails naming a module that reaches itself.
    #[test]
    fn the_modules_import_each_other_without_circles() {
        let graph = imports();
        assert!(graph.contains_key("world") && graph["pipeline"].contains("world"));
        for start in graph.keys() {
            let mut seen = BTreeSet::new();
            let mut todo: Vec<&String> = graph[start].iter().collect();
            while let Some(m) = todo.pop() {
                assert!(
                    m != start,
                    "{start} imports itself round a circle: {graph:?}"
                );
                if seen.insert(m.clone()) {
                    todo.extend(graph.get(m).into_iter().flatten());
                }
            }
        }
    }
}
