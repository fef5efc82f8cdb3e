//! Link and object materials and GraspIt!'s static friction table (`World::initMaterials`,
//! qt5 branch, read not copied): the friction coefficient of a contact is the table's entry
//! for the touching link's material and the object's.

/// GraspIt!'s materials, in the order of its table.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Material {
    Frictionless,
    Glass,
    Metal,
    Plastic,
    Wood,
    Rubber,
    Stone,
}

impl Material {
    /// Every material, in table order.
    pub const ALL: [Material; 7] = [
        Material::Frictionless,
        Material::Glass,
        Material::Metal,
        Material::Plastic,
        Material::Wood,
        Material::Rubber,
        Material::Stone,
    ];

    /// GraspIt!'s name (lower case, as in its model files).
    pub fn as_str(&self) -> &'static str {
        match self {
            Material::Frictionless => "frictionless",
            Material::Glass => "glass",
            Material::Metal => "metal",
            Material::Plastic => "plastic",
            Material::Wood => "wood",
            Material::Rubber => "rubber",
            Material::Stone => "stone",
        }
    }

    /// The material of a name (case and surrounding blanks ignored), `None` if unknown.
    pub fn from_name(name: &str) -> Option<Material> {
        let n = name.trim().to_ascii_lowercase();
        Material::ALL.into_iter().find(|m| m.as_str() == n)
    }

    fn index(self) -> usize {
        Material::ALL
            .iter()
            .position(|&m| m == self)
            .expect("listed")
    }
}

/// GraspIt!'s static friction coefficients (symmetric), rows and columns in
/// [`Material::ALL`] order.
pub const STATIC_FRICTION: [[f64; 7]; 7] = [
    // frictionless glass metal plastic wood rubber stone
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [0.0, 0.2, 0.2, 0.2, 0.3, 1.0, 0.3],
    [0.0, 0.2, 0.2, 0.2, 0.3, 1.0, 0.4],
    [0.0, 0.2, 0.2, 0.3, 0.4, 1.0, 0.4],
    [0.0, 0.3, 0.3, 0.4, 0.4, 1.0, 0.6],
    [0.0, 1.0, 1.0, 1.0, 1.0, 2.0, 1.5],
    [0.0, 0.3, 0.4, 0.4, 0.6, 1.5, 0.7],
];

/// The static friction coefficient of two materials in contact (GraspIt!'s table).
pub fn static_friction(a: Material, b: Material) -> f64 {
    STATIC_FRICTION[a.index()][b.index()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_material_table_is_graspits() {
        for a in Material::ALL {
            assert_eq!(
                Material::from_name(&format!(" {} ", a.as_str().to_uppercase())),
                Some(a)
            );
            for b in Material::ALL {
                assert_eq!(static_friction(a, b), static_friction(b, a));
            }
        }
        use Material::*;
        assert_eq!(static_friction(Rubber, Rubber), 2.0); // the paper's mu
        assert_eq!(static_friction(Wood, Glass), 0.3); // GraspIt!'s Barrett fingers on its mug
        assert_eq!(static_friction(Plastic, Glass), 0.2); // its palm on the mug
        assert_eq!(static_friction(Rubber, Stone), 1.5);
        assert_eq!(static_friction(Stone, Stone), 0.7);
        assert_eq!(static_friction(Frictionless, Rubber), 0.0);
        assert_eq!(Material::from_name("velvet"), None);
    }
}
