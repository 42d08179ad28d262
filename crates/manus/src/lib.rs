pub use manus_anatomy as anatomy;
