#[allow(dead_code, unused_imports)]
mod dataset;

fn main() {}
