//! marblemaze
