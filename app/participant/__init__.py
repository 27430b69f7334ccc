"""What participants use: enrolment, balanced assignment, answers, their pages and JSON API."""
