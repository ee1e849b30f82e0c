//! `osm-scene`: OpenStreetMap extracts to AERIS road scenes.

use aeris_osm::{build_scene, read, search, source_of, RoadFilter, Window};
use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use isac::roads::synthetic::{self, Layout};
use std::path::{Path, PathBuf};

#[derive(Parser, Debug)]
#[command(name = "osm-scene", about = "OpenStreetMap extracts (.osm.pbf, .osm, .osm.bz2) to AERIS road scenes")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Road ways, road nodes, total road length and bounds of an extract.
    Info { osm: PathBuf },
    /// Cut the window around LAT, LON into a scene file.
    Build {
        osm: PathBuf,
        #[arg(long, allow_hyphen_values = true)]
        lat: f64,
        #[arg(long, allow_hyphen_values = true)]
        lon: f64,
        /// Window side, metres (the world's area).
        #[arg(long, default_value_t = 500.0)]
        size: f64,
        #[arg(long)]
        name: String,
        #[arg(long)]
        out: PathBuf,
    },
    /// List the windows whose road density comes closest to each target (km/km²).
    Search {
        osm: PathBuf,
        /// Comma-separated target densities, km/km².
        #[arg(long, value_delimiter = ',', required = true)]
        density: Vec<f64>,
        #[arg(long, default_value_t = 500.0)]
        size: f64,
        /// Spacing of the candidate window centres, metres.
        #[arg(long, default_value_t = 50.0)]
        step: f64,
        #[arg(long, default_value_t = 3)]
        top: usize,
    },
    /// Search, then build the best window for each target: the paper's three scenes from any extract.
    Rebuild {
        osm: PathBuf,
        /// Comma-separated target densities, km/km² (default: the paper's HK-OSM-S1..S3).
        #[arg(long, value_delimiter = ',', default_value = "72.6,15.5,9.8")]
        density: Vec<f64>,
        /// Comma-separated scene names, one per density.
        #[arg(long, value_delimiter = ',', default_value = "grid,corridor,sparse")]
        names: Vec<String>,
        #[arg(long, default_value_t = 500.0)]
        size: f64,
        #[arg(long, default_value_t = 50.0)]
        step: f64,
        #[arg(long)]
        out_dir: PathBuf,
    },
    /// A synthetic scene (grid | corridor | sparse) at a target density, no map data.
    Synth {
        #[arg(long)]
        layout: Layout,
        #[arg(long)]
        density: f64,
        #[arg(long, default_value_t = 500.0)]
        size: f64,
        #[arg(long)]
        out: PathBuf,
    },
}

fn write_scene(scene: &isac::roads::RoadScene, out: &Path) -> Result<()> {
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let header = format!("# AERIS road scene `{}`. {}\n# Rebuild: {}\n", scene.name, scene.attribution, scene.command);
    std::fs::write(out, header + &scene.to_yaml()).with_context(|| format!("writing {}", out.display()))
}

fn build(osm: &Path, window: Window, name: &str, out: &Path, data: &aeris_osm::OsmData) -> Result<String> {
    let command = format!(
        "osm-scene build {} --lat {:.7} --lon {:.7} --size {} --name {name} --out {}",
        osm.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default(),
        window.lat,
        window.lon,
        window.size_m,
        out.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
    );
    let (scene, cut) = build_scene(data, source_of(osm)?, &window, name, command)?;
    write_scene(&scene, out)?;
    Ok(format!(
        "{name}: lat {:.6} lon {:.6}: {:.2} km/km², {} ways, {} graph nodes, {} edges, {} components (largest {:.0}%) \
            -> {}",
        window.lat,
        window.lon,
        cut.density_km_per_km2,
        cut.ways,
        scene.graph.nodes().len(),
        scene.graph.edges().len(),
        cut.components,
        100.0 * cut.largest_component_share,
        out.display()
    ))
}

fn run(cli: Cli) -> Result<String> {
    let filter = RoadFilter::default();
    match cli.command {
        Command::Info { osm } => {
            let data = read(&osm, &filter)?;
            let [a, b, c, d] = data.bounds;
            Ok(format!(
                "{}: {} road ways, {} road nodes, {:.3} km of road, {} references to nodes not in the file, bounds \
                    lat {a:.5}..{c:.5} lon {b:.5}..{d:.5}",
                osm.display(),
                data.ways.len(),
                data.road_node_count(),
                data.road_length_m() / 1e3,
                data.missing_refs
            ))
        }
        Command::Build { osm, lat, lon, size, name, out } => {
            let data = read(&osm, &filter)?;
            build(&osm, Window { lat, lon, size_m: size }, &name, &out, &data)
        }
        Command::Search { osm, density, size, step, top } => {
            let data = read(&osm, &filter)?;
            let mut lines = Vec::new();
            for (target, matches) in density.iter().zip(search(&data, size, step, &density, top)) {
                for m in matches {
                    lines.push(format!(
                        "target {target:6.1}  found {:6.2} km/km²  --lat {:.7} --lon {:.7}",
                        m.density_km_per_km2, m.window.lat, m.window.lon
                    ));
                }
            }
            if lines.is_empty() {
                bail!("{} is smaller than one {size} m window: nothing to search", osm.display());
            }
            Ok(lines.join("\n"))
        }
        Command::Rebuild { osm, density, names, size, step, out_dir } => {
            if names.len() != density.len() {
                bail!("--names has {} names for {} densities", names.len(), density.len());
            }
            let data = read(&osm, &filter)?;
            let mut lines = Vec::new();
            for ((target, name), matches) in density.iter().zip(&names).zip(search(&data, size, step, &density, 1)) {
                let Some(best) = matches.first() else {
                    bail!("{} is smaller than one {size} m window", osm.display());
                };
                let line = build(&osm, best.window, name, &out_dir.join(format!("{name}.yaml")), &data)?;
                lines.push(format!("target {target:.1}: {line}"));
            }
            Ok(lines.join("\n"))
        }
        Command::Synth { layout, density, size, out } => {
            let scene = synthetic::scene(layout, density, size, size)?;
            write_scene(&scene, &out)?;
            Ok(format!(
                "{}: {:.2} km/km², {} edges -> {}",
                scene.name,
                scene.density_km_per_km2,
                scene.graph.edges().len(),
                out.display()
            ))
        }
    }
}

fn main() -> std::process::ExitCode {
    match run(Cli::parse()) {
        Ok(text) => {
            println!("{text}");
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("osm-scene: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
