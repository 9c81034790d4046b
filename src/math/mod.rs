//! Pure numerics shared by the renderer: polynomials and robust real roots
//! ([`poly`]), deterministic sampling ([`sampling`]) and reconstruction filters
//! ([`filter`]). Nothing here knows about scenes or accelerators.

pub mod filter;
pub mod poly;
pub mod sampling;
