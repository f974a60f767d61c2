//! TODO placeholder while helpers work
