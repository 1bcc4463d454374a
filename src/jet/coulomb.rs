//! Coulomb sum (placeholder, being written).
