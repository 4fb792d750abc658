fn main() {} // placeholder: replaced by the issue that owns this benchmark
