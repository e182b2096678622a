//! Physics tests of the DEM core ([`granlab::dem`]): every check is against an analytic
//! result (Hertz theory, impulse laws, rigid-body mechanics) or an exact invariant
//! (conservation laws, Newton's third law, bitwise determinism), never against numbers the
//! engine produced earlier. Each file states the physics it checks and the result it expects.
//! Scene builders and the closed-form formulas the tests share live in [`support`].

mod blowup;
mod determinism;
mod energy;
mod flex;
mod friction;
mod hertz;
mod hold;
mod pairs;
mod pile;
mod restitution;
mod rotation;
mod support;
mod tether;
mod walls;
