//! The paper's notation for axis labels and legends (φ, γ̇, χ_σ, ⟨σ⟩, φ_J), in one place so
//! that every figure names a quantity the same way (the symbols of docs/model.md §6).
//! Subscripts are written `_x`: plotters draws one line of plain text, and Unicode has no
//! subscript σ.

use super::decade;

pub const PHI: &str = "φ";
/// The number of particles.
pub const N: &str = "N";
/// The shear rate with its unit, t₀ = √(m/k) (docs/model.md §1).
pub const RATE: &str = "γ̇ (1/t₀)";
pub const STRAIN: &str = "γ";
/// The elastic shear stress (docs/model.md §6.1) and its ensemble mean, in k/d.
pub const SIGMA: &str = "σ (k/d)";
pub const SIGMA_MEAN: &str = "⟨σ⟩ (k/d)";
pub const CHI_SIGMA: &str = "χ_σ";
pub const Z_MEAN: &str = "⟨z⟩";
pub const CHI_Z: &str = "χ_z";
pub const XI: &str = "ξ (d)";
pub const P_SIGMA: &str = "P(σ)";

/// `γ̇ = 10⁻⁴`: a legend entry for a rate, at its decade when it is one, else as `1.5e-4`.
pub fn rate(g: f64) -> String {
    let k = g.log10().round();
    if (g / 10f64.powf(k) - 1.0).abs() < 1e-9 {
        format!("γ̇ = {}", decade(k as i32))
    } else {
        format!("γ̇ = {g:e}")
    }
}

/// The symbol of a susceptibility as the Widom rows name it (`chi_sigma` → χ_σ, `chi_z` →
/// χ_z); any other name as written.
pub fn observable(name: &str) -> &str {
    match name {
        "chi_sigma" => CHI_SIGMA,
        "chi_z" => CHI_Z,
        o => o,
    }
}

/// `φ = 0.64`: a legend entry for a packing fraction.
pub fn phi(p: f64) -> String {
    format!("φ = {p}")
}

/// A sweep's curve (its swept keys but φ and the seed, `key=value` joined by spaces) in the
/// paper's notation where a key has one: `shear.rate=0.0001` reads `γ̇ = 10⁻⁴`,
/// `contact.friction=0.5` reads `μ = 0.5`; other keys are left as written.
pub fn curve(c: &str) -> String {
    c.split(' ')
        .map(|kv| match kv.split_once('=') {
            Some(("shear.rate", v)) => v.parse().map_or_else(|_| kv.to_string(), rate),
            Some(("contact.friction", v)) => format!("μ = {v}"),
            _ => kv.to_string(),
        })
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_read_as_decades_and_curves_in_the_paper_notation() {
        assert_eq!(rate(1e-4), "γ̇ = 10⁻⁴");
        assert_eq!(rate(1e-2), "γ̇ = 10⁻²");
        assert_eq!(rate(3e-4), "γ̇ = 3e-4");
        assert_eq!(phi(0.641), "φ = 0.641");
        assert_eq!(observable("chi_sigma"), "χ_σ");
        assert_eq!(observable("chi_z"), "χ_z");
        assert_eq!(observable("xi"), "xi");
        assert_eq!(curve("contact.friction=0.1 shear.rate=0.0001"), "μ = 0.1, γ̇ = 10⁻⁴");
        assert_eq!(curve("shear.dynamics=sllod"), "shear.dynamics=sllod");
    }
}
