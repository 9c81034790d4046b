//! Pure numerics shared by the renderer: polynomials and robust real roots
//! ([`poly`]), exact expansion arithmetic for signs of determinant sums
//! ([`expansion`]), deterministic sampling ([`sampling`]) and reconstruction filters
//! ([`filter`]). Nothing here knows about scenes or accelerators.

pub mod expansion;
pub mod filter;
pub mod poly;
pub mod sampling;
