//! `ibo`: the front door. `main` only parses arguments, runs, and prints errors.

mod external;

fn main() {
    println!("ibo");
}
