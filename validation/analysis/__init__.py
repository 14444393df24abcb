"""What the model says: steady turns (trim), linear models (linearize), the heading
controller's design (heading_design), the paper's claims (claims) and the two models
side by side (comparison)."""
