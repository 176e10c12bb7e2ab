//! The viewer's terrain choice: the scenario's terrain, flat ground, or a generated field of
//! any family (`[terrain] kind = "generated"`, the same generator as `twin sweep`) with the
//! family's two roughness parameters on sliders.

use crate::terrain::families::Family;
use eframe::egui;

/// ISO 8608 road classes, roughest last.
const ISO_CLASSES: [&str; 8] = ["A", "B", "C", "D", "E", "F", "G", "H"];

/// A generated terrain as the panel sets it: the family and its two parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Generated {
    /// The family.
    pub family: Family,
    /// gaussian: RMS height, m; iso8608: the class index (0 = A); obstacles: height, m;
    /// slope: rise along +x, rad.
    pub a: f64,
    /// gaussian: correlation length, m; iso8608: length scale; obstacles: spacing, m;
    /// slope: unused.
    pub b: f64,
    /// Seed of the random families (Regenerate draws the next).
    pub seed: u64,
}

/// Which terrain the panel asks for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TerrainChoice {
    /// The scenario's own.
    Scenario,
    /// Flat ground.
    Flat,
    /// A generated field.
    Generated(Generated),
}

impl Generated {
    /// The family's defaults: a moderate field the robot crosses.
    pub fn new(family: Family) -> Self {
        let (a, b) = match family {
            Family::Gaussian => (0.008, 0.25),
            Family::Iso8608 => (3.0, 0.1),
            Family::Obstacles => (0.01, 1.0),
            Family::Slope => (0.03, 0.0),
        };
        Self {
            family,
            a,
            b,
            seed: 1,
        }
    }

    /// The sliders' ranges of `a` and (where the family has one) `b`, and their labels.
    pub fn ranges(family: Family) -> [Option<(f64, f64, &'static str)>; 2] {
        match family {
            Family::Gaussian => [
                Some((0.0, 0.04, "RMS height (m)")),
                Some((0.05, 1.0, "correlation (m)")),
            ],
            Family::Iso8608 => [
                Some((0.0, (ISO_CLASSES.len() - 1) as f64, "road class")),
                Some((0.02, 1.0, "length scale")),
            ],
            Family::Obstacles => [
                Some((0.0, 0.05, "bump height (m)")),
                Some((0.3, 3.0, "spacing (m)")),
            ],
            Family::Slope => [Some((-0.15, 0.15, "slope (rad)")), None],
        }
    }

    /// The family's sliders.
    pub fn sliders(&mut self, ui: &mut egui::Ui) {
        let [ra, rb] = Self::ranges(self.family);
        if let Some((lo, hi, label)) = ra {
            if self.family == Family::Iso8608 {
                let mut k = self.a.round() as usize;
                ui.add(
                    egui::Slider::new(&mut k, lo as usize..=hi as usize)
                        .custom_formatter(|v, _| ISO_CLASSES[v as usize].to_string())
                        .text(label),
                );
                self.a = k as f64;
            } else {
                ui.add(egui::Slider::new(&mut self.a, lo..=hi).text(label));
            }
        }
        if let Some((lo, hi, label)) = rb {
            ui.add(egui::Slider::new(&mut self.b, lo..=hi).text(label));
        }
    }

    /// `iso8608`: the road class `a` picks.
    fn iso_class(&self) -> &'static str {
        ISO_CLASSES[(self.a.round() as usize).min(ISO_CLASSES.len() - 1)]
    }

    /// The terrain it makes, typed (a 20 m field of 256 nodes a side).
    pub fn spec(&self) -> crate::terrain::GeneratedTerrain {
        let mut t = crate::terrain::GeneratedTerrain::new(self.family);
        t.seed = self.seed;
        t.size_m = 20.0;
        t.cells = 256;
        match self.family {
            Family::Gaussian => {
                t.rms_height_m = Some(self.a);
                t.correlation_m = Some(self.b);
            }
            Family::Iso8608 => {
                t.class = Some(self.iso_class().to_string());
                t.length_scale = self.b;
            }
            Family::Obstacles => {
                t.height_m = Some(self.a);
                t.spacing_m = Some(self.b);
            }
            Family::Slope => t.slope_rad = Some(self.a),
        }
        t
    }

    /// The same terrain as a `twin run --set` override, for a command line that reproduces
    /// a viewer run: [`Self::spec`] written by [`Patch::args`](crate::run::scenario::Patch::args)
    /// (a test checks that it parses back to it).
    pub fn override_line(&self) -> String {
        terrain_override(&crate::run::scenario::TerrainSpec::Generated(self.spec()))
    }

    /// For the status line.
    pub fn describe(&self) -> String {
        match self.family {
            Family::Gaussian => format!(
                "Gaussian terrain, RMS {:.1} mm, correlation {:.2} m",
                self.a * 1e3,
                self.b
            ),
            Family::Iso8608 => format!(
                "ISO 8608 class {} road at scale {:.2}",
                self.iso_class(),
                self.b
            ),
            Family::Obstacles => {
                format!("bumps {:.1} mm high, {:.2} m apart", self.a * 1e3, self.b)
            }
            Family::Slope => format!("a slope of {:.3} rad", self.a),
        }
    }
}

impl TerrainChoice {
    /// The scenario overrides for it (none for the scenario's own).
    pub fn override_line(&self) -> Option<String> {
        match self {
            Self::Scenario => None,
            Self::Flat | Self::Generated(_) => self.spec().as_ref().map(terrain_override),
        }
    }

    /// The terrain it puts in the scenario, typed (`None`: the scenario's own).
    pub fn spec(&self) -> Option<crate::run::scenario::TerrainSpec> {
        use crate::run::scenario::{FlatSpec, TerrainSpec};
        match self {
            Self::Scenario => None,
            Self::Flat => Some(TerrainSpec::Flat(FlatSpec::default())),
            Self::Generated(g) => Some(TerrainSpec::Generated(g.spec())),
        }
    }

    /// For the status line.
    pub fn describe(&self) -> String {
        match self {
            Self::Scenario => "the scenario's terrain".into(),
            Self::Flat => "flat ground".into(),
            Self::Generated(g) => g.describe(),
        }
    }

    /// The panel: the choice, the family's sliders; `true` when Regenerate was pressed (the
    /// choice then holds the next seed).
    pub fn panel(&mut self, ui: &mut egui::Ui, last: &mut Generated) -> bool {
        const FAMILIES: [(Family, &str); 4] = [
            (Family::Gaussian, "Gaussian"),
            (Family::Iso8608, "ISO 8608"),
            (Family::Obstacles, "bumps"),
            (Family::Slope, "slope"),
        ];
        ui.horizontal(|ui| {
            ui.radio_value(self, Self::Scenario, "scenario");
            ui.radio_value(self, Self::Flat, "flat");
            if ui
                .radio(matches!(self, Self::Generated(_)), "generated")
                .clicked()
            {
                *self = Self::Generated(*last);
            }
        });
        if let Self::Generated(g) = self {
            egui::ComboBox::from_id_salt("terrain family")
                .selected_text(
                    FAMILIES
                        .iter()
                        .find(|(f, _)| *f == g.family)
                        .map_or("", |(_, n)| *n),
                )
                .show_ui(ui, |ui| {
                    for (f, name) in FAMILIES {
                        if ui.selectable_label(g.family == f, name).clicked() && g.family != f {
                            *g = Generated::new(f);
                        }
                    }
                });
            g.sliders(ui);
            *last = *g;
        }
        let regenerate = ui.button("Regenerate terrain").clicked();
        if regenerate && let Self::Generated(g) = self {
            g.seed += 1;
            *last = *g;
        }
        regenerate
    }
}

/// `terrain=...`, the `--set` text of a terrain spec.
fn terrain_override(spec: &crate::run::scenario::TerrainSpec) -> String {
    let mut p = crate::run::scenario::Patch::new();
    if let Ok(v) = toml::Value::try_from(spec) {
        p.set("terrain", v);
    }
    p.args().pop().unwrap_or_default()
}
