fn main() {
    islc::cli::main();
}
