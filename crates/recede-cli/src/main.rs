//! The `recede` command line.

fn main() {
    println!("recede");
}
