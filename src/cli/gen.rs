//! `ranc gen`: generated specs, networks and worlds.

use super::common::EXIT_INPUT;
use clap::{Subcommand, ValueEnum};

#[derive(Clone, Copy, ValueEnum)]
pub enum ChainVariant {
    Strong,
    Fair,
    Stuck,
}

#[derive(Subcommand)]
pub enum GenFamily {
    /// N bool sensors, N actions: 2^N states; writes chainN.bnet and chainN.ran.json.
    Chain {
        /// The number of bool sensors and actions: 2 to 32.
        n: usize,
        #[arg(long, value_enum, default_value = "strong")]
        variant: ChainVariant,
        /// The directory to write into (created if missing).
        #[arg(long, default_value = ".")]
        out_dir: String,
    },
    /// A random small spec from a seed, printed to standard output.
    Random {
        /// The generator's seed: the same seed gives the same spec.
        seed: u64,
        /// Also write a random network for the spec (not compiled, so of any verdict) to this file.
        #[arg(long, value_name = "FILE")]
        ran: Option<String>,
    },
    /// A generated rover world (TOML), printed to standard output.
    World {
        /// The generator's seed (as `ranc simulate --seed`).
        seed: u64,
    },
}

pub fn run(family: GenFamily) -> u8 {
    match family {
        GenFamily::Chain { n, variant, out_dir } => {
            if !(2..=32).contains(&n) {
                eprintln!("error: the chain family takes 2 to 32 sensors");
                return EXIT_INPUT;
            }
            let v = match variant {
                ChainVariant::Strong => ranc::gen::Chain::Strong,
                ChainVariant::Fair => ranc::gen::Chain::Fair,
                ChainVariant::Stuck => ranc::gen::Chain::Stuck,
            };
            let (spec, ran) = ranc::gen::chain(n, v);
            let dir = std::path::Path::new(&out_dir);
            let files = [(format!("chain{n}.bnet"), spec), (format!("chain{n}.ran.json"), ran)];
            // Both or neither: never half a pair.
            for (name, _) in &files {
                let path = dir.join(name);
                if path.exists() {
                    eprintln!(
                        "error: `{}` exists; not overwriting it (nothing was written)",
                        path.display()
                    );
                    return EXIT_INPUT;
                }
            }
            if let Err(e) = std::fs::create_dir_all(dir) {
                eprintln!("error: cannot create the directory `{}`: {e}", dir.display());
                return EXIT_INPUT;
            }
            for (name, text) in &files {
                let path = dir.join(name);
                if let Err(e) = std::fs::write(&path, text) {
                    eprintln!("error: cannot write `{}`: {e}", path.display());
                    return EXIT_INPUT;
                }
                println!("wrote {}", path.display());
            }
            0
        }
        GenFamily::World { seed } => {
            print!(
                "{}",
                ranc::sim::world::World::generate(seed, &Default::default()).to_toml()
            );
            0
        }
        GenFamily::Random { seed, ran } => {
            let spec = ranc::gen::random_spec(seed, ranc::gen::RandomSize::default());
            if let Some(path) = ran {
                if std::path::Path::new(&path).exists() {
                    eprintln!("error: `{path}` exists; not overwriting it (nothing was written)");
                    return EXIT_INPUT;
                }
                let checked = ranc::spec::check_text(&format!("random-{seed}.bnet"), &spec, &Default::default());
                let Some(model) = checked.model else {
                    eprintln!("error: the random spec of seed {seed} does not check (its invariant or goal leaves no state); try another seed");
                    return EXIT_INPUT;
                };
                let file = ranc::gen::random_ran(&model, seed, 4);
                let text = serde_json::to_string_pretty(&file).expect("a RAN file serializes") + "\n";
                if let Err(e) = std::fs::write(&path, text) {
                    eprintln!("error: cannot write `{path}`: {e}");
                    return EXIT_INPUT;
                }
            }
            print!("{spec}");
            0
        }
    }
}
