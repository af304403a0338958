//! mbpolicy
