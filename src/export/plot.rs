//! Top-down plots like the paper's figure: static cloud blue, constraint cloud red,
//! vanilla paths magenta (A*) and yellow (RRT*), STPR paths black (A*) and green
//! (RRT*), start and goal marked, rooms labelled. PNG or SVG by the file's extension.
//! A certified run also shows its proof: the cells shaded FREE (green), BLOCKED (red)
//! and undecided (yellow), the undecided cells in the way outlined, the static shapes'
//! footprints, and its path in orange.

use std::path::Path;

use plotters::prelude::*;
use stpr_planner::cells::{CellLabel, Rect};
use stpr_planner::geometry::{Aabb, Point};

use crate::scenario::Room;

pub struct PathLine {
    pub label: String,
    pub color: RGBColor,
    pub path: Vec<[f64; 3]>,
}

pub const VANILLA_ASTAR: RGBColor = RGBColor(220, 0, 220);
pub const VANILLA_RRT: RGBColor = RGBColor(230, 200, 0);
pub const STPR_ASTAR: RGBColor = RGBColor(0, 0, 0);
pub const STPR_RRT: RGBColor = RGBColor(0, 160, 0);
pub const CERTIFIED: RGBColor = RGBColor(230, 110, 0);
const FREE_CELL: RGBColor = RGBColor(214, 240, 214);
const BLOCKED_CELL: RGBColor = RGBColor(242, 200, 200);
const MIXED_CELL: RGBColor = RGBColor(250, 236, 170);
const IN_THE_WAY: RGBColor = RGBColor(200, 120, 0);
const SHAPE: RGBColor = RGBColor(110, 110, 110);

pub struct Figure<'a> {
    pub title: String,
    pub bounds: Aabb,
    pub static_points: &'a [Point],
    pub constraint_points: &'a [Point],
    pub paths: Vec<PathLine>,
    pub start: [f64; 3],
    pub goal: [f64; 3],
    pub rooms: &'a [Room],
    /// Certified mode: every cell with its label.
    pub cells: &'a [(Rect, CellLabel)],
    /// Certified mode, undecided: the cells in the way.
    pub in_the_way: &'a [Rect],
    /// Footprints (x-y boxes) of the static shapes.
    pub shapes: Vec<Aabb>,
}

/// Registers DejaVu Sans (Debian's fonts-dejavu-core) for labels; without it the plot
/// is drawn without text.
fn font_available() -> bool {
    static FONT: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *FONT.get_or_init(|| {
        for p in [
            "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
            "/usr/share/fonts/TTF/DejaVuSans.ttf",
            "/usr/share/fonts/dejavu/DejaVuSans.ttf",
        ] {
            if let Ok(bytes) = std::fs::read(p) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return true;
                }
            }
        }
        false
    })
}

pub fn draw(fig: &Figure, file: &Path) -> anyhow::Result<()> {
    let b = fig.bounds;
    let (w, h) = (b.max.x - b.min.x, b.max.y - b.min.y);
    let px = 80.0;
    let size = ((w * px) as u32 + 120, (h * px) as u32 + 80);
    let svg = file
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("svg"));
    if svg {
        let root = SVGBackend::new(file, size).into_drawing_area();
        render(root, fig)?;
    } else {
        let root = BitMapBackend::new(file, size).into_drawing_area();
        render(root, fig)?;
    }
    Ok(())
}

fn render<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    fig: &Figure,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let text = font_available();
    root.fill(&WHITE).map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let b = fig.bounds;
    let mut builder = ChartBuilder::on(&root);
    builder.margin(10);
    if text {
        builder
            .caption(&fig.title, ("sans-serif", 20))
            .x_label_area_size(30)
            .y_label_area_size(40);
    }
    let mut chart = builder
        .build_cartesian_2d(b.min.x..b.max.x, b.min.y..b.max.y)
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    if text {
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("x (m)")
            .y_desc("y (m)")
            .draw()
            .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    }
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow::anyhow!("{e:?}");
    let corners = |c: &Rect| [(c.x0, c.y0), (c.x1, c.y1)];
    chart
        .draw_series(fig.cells.iter().map(|(c, label)| {
            let colour = match label {
                CellLabel::Free => FREE_CELL,
                CellLabel::Blocked => BLOCKED_CELL,
                CellLabel::Mixed => MIXED_CELL,
            };
            Rectangle::new(corners(c), colour.filled())
        }))
        .map_err(err)?;
    chart
        .draw_series(
            fig.in_the_way
                .iter()
                .map(|c| Rectangle::new(corners(c), IN_THE_WAY.stroke_width(2))),
        )
        .map_err(err)?;
    chart
        .draw_series(fig.shapes.iter().map(|b| {
            Rectangle::new(
                [(b.min.x, b.min.y), (b.max.x, b.max.y)],
                SHAPE.mix(0.35).filled(),
            )
        }))
        .map_err(err)?;
    for room in fig.rooms {
        let r = room.bounds;
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(r[0], r[2]), (r[1], r[3])],
                RGBColor(235, 235, 235).stroke_width(1),
            )))
            .map_err(err)?;
        if text {
            chart
                .draw_series(std::iter::once(Text::new(
                    room.name.clone(),
                    (r[0] + 0.15, r[3] - 0.15),
                    ("sans-serif", 16).into_font().color(&RGBColor(90, 90, 90)),
                )))
                .map_err(err)?;
        }
    }
    chart
        .draw_series(
            fig.static_points
                .iter()
                .map(|p| Circle::new((p.x, p.y), 1, BLUE.mix(0.5).filled())),
        )
        .map_err(err)?;
    chart
        .draw_series(
            fig.constraint_points
                .iter()
                .map(|p| Circle::new((p.x, p.y), 1, RED.mix(0.6).filled())),
        )
        .map_err(err)?;
    for line in &fig.paths {
        let color = line.color;
        let series = chart
            .draw_series(LineSeries::new(
                line.path.iter().map(|p| (p[0], p[1])),
                color.stroke_width(3),
            ))
            .map_err(err)?;
        if text {
            series.label(line.label.clone()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3))
            });
        }
    }
    chart
        .draw_series(std::iter::once(Circle::new(
            (fig.start[0], fig.start[1]),
            7,
            GREEN.filled(),
        )))
        .map_err(err)?;
    chart
        .draw_series(std::iter::once(TriangleMarker::new(
            (fig.goal[0], fig.goal[1]),
            9,
            RED.filled(),
        )))
        .map_err(err)?;
    if text {
        chart
            .draw_series([
                Text::new(
                    "start",
                    (fig.start[0] + 0.15, fig.start[1] + 0.15),
                    ("sans-serif", 14).into_font(),
                ),
                Text::new(
                    "goal",
                    (fig.goal[0] + 0.15, fig.goal[1] + 0.15),
                    ("sans-serif", 14).into_font(),
                ),
            ])
            .map_err(err)?;
        if !fig.paths.is_empty() {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .position(SeriesLabelPosition::LowerRight)
                .draw()
                .map_err(err)?;
        }
    }
    root.present().map_err(|e| anyhow::anyhow!("{e:?}"))?;
    Ok(())
}
