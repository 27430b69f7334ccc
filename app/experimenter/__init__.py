"""What experimenters use: accounts, the dashboard, downloads, labelling and background jobs."""
