"""The engines that run the hybrid system: the compiled core (C++ on Pinocchio) and its generated tier (CasADi)."""
