//! Writes a generated scene to stdout: gen_scene FAMILY N SEED.
fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let f: raymarch::gen::Family = a[0].parse().unwrap();
    print!("{}", raymarch::gen::generate(f, a[1].parse().unwrap(), a[2].parse().unwrap()));
}
