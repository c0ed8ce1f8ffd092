//! skin (in progress)
