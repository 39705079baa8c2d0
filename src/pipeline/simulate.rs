//! `simulate`: run a program through the digital twin of the profile.
